"""Config values are checked at load: finite, in range, named by key path; YAML syntax errors
are one line with file and line; every preset in configs/ is read by something (issue 14
item 12)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import pytest

from shapegrasp_env.config import (
    POSITIVE,
    ConfigError,
    Range,
    check_fields,
    from_mapping,
    from_yaml,
    load_yaml,
    replace,
)
from shapegrasp_env.envs.config import scenario_config
from shapegrasp_env.perception.config import PerceptionConfig
from shapegrasp_env.sim.scene import SceneConfig
from shapegrasp_env.sim.sensor import SensorConfig
from shapegrasp_env.sim.trial import TrialConfig

CONFIGS = Path(__file__).resolve().parents[1] / "configs"
NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("bad", [NAN, INF, -INF], ids=["nan", "inf", "-inf"])
@pytest.mark.parametrize(
    ("cls", "data", "key"),
    [
        (TrialConfig, {"hold_s": "BAD"}, "hold_s"),
        (TrialConfig, {"arm": {"max_joint_speed": [1.5, "BAD", 1.5, 3, 3, 3]}},
         r"arm\.max_joint_speed\[1\]"),
        (TrialConfig, {"via_offsets": [[0.1, 0.0], [0.0, "BAD"]]}, r"via_offsets\[1\]\[1\]"),
        (SceneConfig, {"hand": {"stall_margin": "BAD"}}, r"hand\.stall_margin"),
        (SensorConfig, {"baseline_m": "BAD"}, "baseline_m"),
        (PerceptionConfig, {"ransac": {"inlier_angle_deg": "BAD"}}, r"ransac\.inlier_angle_deg"),
        (PerceptionConfig, {"segmentation": {"max_extent": "BAD"}},
         r"segmentation\.max_extent"),
        (PerceptionConfig, {"cylinder": {"min_view_angle_deg": "BAD"}},
         r"cylinder\.min_view_angle_deg"),
        (PerceptionConfig, {"centroid": {"coplanar_angle_deg": "BAD"}},
         r"centroid\.coplanar_angle_deg"),
        (PerceptionConfig, {"box": {"max_length": "BAD"}}, r"box\.max_length"),
    ],
)
def test_non_finite_numbers_are_rejected_at_load_naming_the_key(cls, data, key, bad) -> None:
    data = _substitute(data, bad)
    with pytest.raises(ConfigError, match=rf"^{key}: must be a finite number"):
        from_mapping(cls, data)


def _substitute(value, bad):
    if value == "BAD":
        return bad
    if isinstance(value, dict):
        return {k: _substitute(v, bad) for k, v in value.items()}
    if isinstance(value, list):
        return [_substitute(v, bad) for v in value]
    return value


@pytest.mark.parametrize(
    ("kwargs", "key"),
    [
        ({"hold_s": NAN}, "hold_s: must be a finite"),
        ({"hold_s": -1.0}, "hold_s: must be >= 0"),
        ({"lift_height": 0.0}, "lift_height: must be > 0"),
        ({"sensor": {"baseline_m": NAN}}, r"sensor\.baseline_m"),
        ({"perception": {"tracking": {"max_angle_deg": NAN}}},
         r"perception\.tracking\.max_angle_deg"),
        ({"perception": {"refine": {"weight": -1.0}}}, r"perception\.refine\.weight: must be >= 0"),
        ({"perception": {"pregrasp": {"min_score": 1.5}}},
         r"perception\.pregrasp\.min_score: must be <= 1"),
        ({"perception": {"segmentation": {"threshold_sets": [
            {"t_depth": 0.01, "t_angle_deg": NAN, "t_curvature": 0.1}]}}},
         r"perception\.segmentation\.threshold_sets\[0\]\.t_angle_deg"),
        ({"perception": {"sphere": {"min_radius": 0.2}}}, r"perception\.sphere\.min_radius"),
        ({"n_viewpoints": 0}, "n_viewpoints: must be >= 1"),
    ],
)
def test_env_kwargs_are_checked_with_the_full_key_path(kwargs, key) -> None:
    with pytest.raises(ConfigError, match=key):
        gym.make("shapegrasp_env:ShapeGrasp-Table-v0", fast=True, **kwargs)


def test_direct_construction_is_checked_too() -> None:
    with pytest.raises(ConfigError, match="hold_s: must be a finite number"):
        TrialConfig(hold_s=NAN)
    with pytest.raises(ConfigError, match="compliant_fraction: must be <= 1"):
        TrialConfig(compliant_fraction=2.0)
    base = scenario_config("table")
    with pytest.raises(ConfigError, match="sensor_hz: must be > 0"):
        replace(base, {"sensor_hz": -5.0})
    from shapegrasp_env.sim.arm import ArmConfig
    from shapegrasp_env.sim.hand import HandConfig

    with pytest.raises(ConfigError, match="baseline_m: must be a finite number"):
        SensorConfig(baseline_m=NAN)
    with pytest.raises(ConfigError, match="stall_margin: must be a finite number"):
        HandConfig(stall_margin=NAN)
    with pytest.raises(ConfigError, match=r"max_joint_speed\[1\]: must be a finite number"):
        ArmConfig(max_joint_speed=(1.5, NAN, 1.5, 3.0, 3.0, 3.0))
    with pytest.raises(ConfigError, match="tripod_adhesion: must be >= 0"):
        SceneConfig(tripod_adhesion=-1.0)


def test_defaults_and_presets_pass_the_checks() -> None:
    for cls in (TrialConfig, SceneConfig, SensorConfig, PerceptionConfig):
        assert from_mapping(cls, {}) == cls()
    assert from_yaml(PerceptionConfig, CONFIGS / "perception.yaml") == PerceptionConfig()
    assert from_yaml(SensorConfig, CONFIGS / "sensor.yaml") == SensorConfig()


# ----------------------------------------------------------- the mechanism, for any config
@dataclass(frozen=True)
class Child:
    rate: float = 1.0
    sizes: tuple[float, ...] = (1.0, 2.0)

    def __post_init__(self) -> None:
        check_fields(self, {"rate": POSITIVE}, default=Range(ge=0.0, le=10.0))


@dataclass(frozen=True)
class Parent:
    count: int = 1
    child: Child = field(default_factory=Child)

    def __post_init__(self) -> None:
        check_fields(self, {"count": Range(ge=1)})


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"count": 0}, "count: must be >= 1, got 0"),
        ({"child": {"rate": 0}}, r"child\.rate: must be > 0, got 0.0"),
        ({"child": {"sizes": [1, 11]}}, r"child\.sizes\[1\]: must be <= 10, got 11.0"),
        ({"child": {"sizes": [1, NAN]}}, r"child\.sizes\[1\]: must be a finite number"),
    ],
)
def test_check_fields_errors_carry_the_nested_key_path(data, message) -> None:
    with pytest.raises(ConfigError, match=f"^{message}"):
        from_mapping(Parent, data)


def test_check_fields_rejects_ranges_for_unknown_fields() -> None:
    @dataclass(frozen=True)
    class Typo:
        rate: float = 1.0

        def __post_init__(self) -> None:
            check_fields(self, {"rat": POSITIVE})

    with pytest.raises(TypeError, match="rat"):
        Typo()


def test_range_violations_say_what_is_allowed() -> None:
    assert Range(gt=0.0).violation(1.0) is None
    assert Range(gt=0.0).violation(0.0) == "must be > 0, got 0.0"
    assert Range(ge=0.0, le=1.0).violation(math.nan) == "must be a finite number, got nan"
    assert Range(lt=90.0).violation(90.0) == "must be < 90, got 90.0"


# ------------------------------------------------------------------------ YAML syntax errors
BROKEN = "ppo:\n  learning_rate: 0.001\n  batch_size: [64\ntimesteps: 10\n"


def test_yaml_syntax_error_is_one_line_with_file_and_line(tmp_path: Path) -> None:
    bad = tmp_path / "broken.yaml"
    bad.write_text(BROKEN)
    with pytest.raises(ConfigError) as err:
        load_yaml(bad)
    message = str(err.value)
    assert "\n" not in message
    assert message.startswith(f"{bad}:4:") and "YAML syntax error" in message


def test_yaml_that_is_not_text_is_a_config_error(tmp_path: Path) -> None:
    bad = tmp_path / "binary.yaml"
    bad.write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(ConfigError, match="binary.yaml"):
        load_yaml(bad)


def test_train_cli_reports_a_broken_preset_in_one_line(tmp_path: Path, capsys) -> None:
    pytest.importorskip("sb3_contrib")
    from shapegrasp_env.evaluation.train_cli import main

    bad = tmp_path / "broken.yaml"
    bad.write_text(BROKEN)
    assert main(["--config", str(bad), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and str(bad) in err and len(err.splitlines()) == 1
    assert not (tmp_path / "run" / "model.zip").exists()


def test_bench_cli_reports_a_broken_preset_in_one_line(tmp_path: Path, capsys) -> None:
    from shapegrasp_env.cli import bench_main

    bad = tmp_path / "broken.yaml"
    bad.write_text("width: [320\n")
    assert bench_main(["sensor", "--config", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and f"{bad}:2:" in err and len(err.splitlines()) == 1


def test_bench_cli_reports_a_bad_argument_in_one_line(capsys) -> None:
    from shapegrasp_env.cli import bench_main

    assert bench_main(["perception", "--width", "10"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "error: image too small: 10x240"
    for argv, start in ((["env", "--episodes", "0"], "error: need --workers >= 1"),
                        (["trial", "--repeats", "0"], "error: --repeats must be >= 1")):
        assert bench_main(argv) == 2, argv
        err = capsys.readouterr().err.strip()
        assert err.startswith(start) and len(err.splitlines()) == 1, err


# -------------------------------------------------------- every preset is read by something
PRESET_READERS = {
    "perception.yaml": PerceptionConfig,  # perceive.py --config, PerceptionPipeline(config)
    "sensor.yaml": SensorConfig,  # benchmark.py sensor --config, env kwargs sensor={...}
}


def test_every_preset_in_configs_loads_into_the_config_that_reads_it() -> None:
    from shapegrasp_env.evaluation.training import TrainConfig

    presets = sorted(p.name for p in CONFIGS.glob("*.yaml"))
    assert "robot.yaml" not in presets  # it was read by nothing the envs use; removed
    for name in presets:
        cls = PRESET_READERS.get(name, TrainConfig if name.startswith("train_") else None)
        assert cls is not None, f"configs/{name} is read by nothing this test knows"
        from_yaml(cls, CONFIGS / name)
