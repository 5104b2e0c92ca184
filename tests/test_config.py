"""The typed config loader rejects what a preset gets wrong, naming the key path."""

from dataclasses import dataclass, field

import pytest

from shapegrasp_env.config import ConfigError, from_mapping, load_yaml, replace, to_dict


@dataclass(frozen=True)
class Inner:
    t_depth: float = 0.02
    sizes: tuple[float, ...] = (0.1, 0.2)


@dataclass(frozen=True)
class Outer:
    name: str = "a"
    count: int = 3
    enabled: bool = True
    inner: Inner = field(default_factory=Inner)


def test_defaults_and_overrides_apply() -> None:
    cfg = from_mapping(Outer, {"count": 5, "inner": {"t_depth": 1}})
    assert cfg.count == 5
    assert cfg.inner.t_depth == 1.0 and isinstance(cfg.inner.t_depth, float)
    assert cfg.inner.sizes == (0.1, 0.2)


def test_unknown_key_names_the_path() -> None:
    with pytest.raises(ConfigError, match=r"inner\.t_dept\b"):
        from_mapping(Outer, {"inner": {"t_dept": 0.1}})


@pytest.mark.parametrize(
    ("data", "path"),
    [
        ({"count": "three"}, "count"),
        ({"enabled": 1}, "enabled"),
        ({"inner": {"sizes": 3}}, "inner.sizes"),
        ({"inner": {"sizes": [0.1, "x"]}}, r"inner.sizes\[1\]"),
        ({"count": 2.5}, "count"),
    ],
)
def test_wrong_type_names_the_path(data: dict, path: str) -> None:
    with pytest.raises(ConfigError, match=path):
        from_mapping(Outer, data)


def test_replace_keeps_untouched_nested_values() -> None:
    base = from_mapping(Outer, {"inner": {"t_depth": 0.5}})
    cfg = replace(base, {"inner": {"sizes": [1, 2, 3]}})
    assert cfg.inner == Inner(t_depth=0.5, sizes=(1.0, 2.0, 3.0))
    assert to_dict(cfg)["inner"]["sizes"] == [1.0, 2.0, 3.0]


def test_yaml_top_level_must_be_mapping(tmp_path) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_yaml(p)
    with pytest.raises(ConfigError, match="not found"):
        load_yaml(tmp_path / "missing.yaml")
