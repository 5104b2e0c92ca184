"""Typed configuration: frozen dataclasses hold defaults, YAML files override them.

Every config in the project is a frozen dataclass. ``from_mapping`` builds one from a plain
mapping (parsed YAML), rejecting unknown keys, values of the wrong type and non-finite numbers
(NaN, inf) with a ``ConfigError`` that names the full key path
(``perception.segmentation.t_depth``), so a typo in a preset fails loudly instead of silently
keeping a default.

Ranges: a dataclass checks its own fields in ``__post_init__`` with ``check_fields``, which
also rejects any non-finite number in any numeric field (so direct construction is checked
too)::

    @dataclass(frozen=True)
    class TrainConfig:
        batch_size: int = 64
        learning_rate: float = 3e-4

        def __post_init__(self) -> None:
            check_fields(self, {"batch_size": Range(ge=1), "learning_rate": POSITIVE})

The loader prefixes the key path of a nested config to what ``check_fields`` (or any
``ValueError`` of a ``__post_init__``) reports: ``trial.arm.max_joint_speed[2]: must be > 0``.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or key is not valid; the message names the key path.

    ``key`` (when given) is the offending key relative to the config that raised it, and
    ``reason`` what is wrong with it; the loader uses them to put the full path in front.
    """

    def __init__(self, message: str, key: str | None = None, reason: str | None = None) -> None:
        super().__init__(message)
        self.key = key
        self.reason = reason

    @classmethod
    def at(cls, key: str, reason: str) -> ConfigError:
        """``key: reason``, remembering both parts."""
        return cls(f"{key}: {reason}", key=key, reason=reason)


@dataclasses.dataclass(frozen=True)
class Range:
    """Allowed interval of a numeric config field; ``None`` leaves a side open.

    ``gt``/``ge`` are the strict/inclusive lower bound, ``lt``/``le`` the upper ones.
    """

    ge: float | None = None
    gt: float | None = None
    le: float | None = None
    lt: float | None = None

    def violation(self, value: float) -> str | None:
        """What is wrong with ``value`` (None if it is finite and inside)."""
        if not math.isfinite(value):
            return f"must be a finite number, got {value!r}"
        if self.ge is not None and not value >= self.ge:
            return f"must be >= {self.ge:g}, got {value!r}"
        if self.gt is not None and not value > self.gt:
            return f"must be > {self.gt:g}, got {value!r}"
        if self.le is not None and not value <= self.le:
            return f"must be <= {self.le:g}, got {value!r}"
        if self.lt is not None and not value < self.lt:
            return f"must be < {self.lt:g}, got {value!r}"
        return None


FINITE = Range()
"""Any finite number."""
POSITIVE = Range(gt=0.0)
NON_NEGATIVE = Range(ge=0.0)
FRACTION = Range(ge=0.0, le=1.0)
"""A share in [0, 1]."""


def check_fields(
    config: Any, ranges: Mapping[str, Range] | None = None, default: Range = FINITE
) -> None:
    """ConfigError naming the field unless every number in ``config``'s fields is in range.

    Every int/float field of dataclass instance ``config``, and every number inside a tuple or
    list field (nested ones too), must be finite and inside ``ranges[name]``, or ``default``
    for fields not in ``ranges``. Booleans, strings, None and nested dataclasses are skipped
    (a nested config checks itself). A name in ``ranges`` that is no field is a TypeError.
    """
    ranges = dict(ranges or {})
    names = {f.name for f in dataclasses.fields(config)}
    missing = sorted(set(ranges) - names)
    if missing:
        raise TypeError(f"{type(config).__name__} has no field(s) {missing}")
    for name in names:
        _check_number(getattr(config, name), ranges.get(name, default), name)


def _check_number(value: Any, allowed: Range, key: str) -> None:
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return
    if isinstance(value, (tuple, list)):
        for i, item in enumerate(value):
            _check_number(item, allowed, f"{key}[{i}]")
        return
    if isinstance(value, (int, float)):
        problem = allowed.violation(value)
        if problem is not None:
            raise ConfigError.at(key, problem)


def load_yaml(path: str | Path) -> dict[str, Any]:
    """Read a YAML file that must hold a mapping at its top level.

    A syntax error is a one-line ``ConfigError`` with the file, line and column.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file not found: {path}")
    try:
        with path.open() as f:
            data = yaml.safe_load(f)
    except yaml.YAMLError as exc:
        raise ConfigError(_yaml_error_line(path, exc)) from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not a text (UTF-8) file: {exc.reason}") from None
    if data is None:
        return {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: top level must be a mapping, got {type(data).__name__}")
    return dict(data)


def _yaml_error_line(path: Path, exc: yaml.YAMLError) -> str:
    """``file:line:column: YAML syntax error: problem`` (lines counted from 1)."""
    mark = getattr(exc, "problem_mark", None)
    where = f"{path}:{mark.line + 1}:{mark.column + 1}" if mark is not None else str(path)
    problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
    context = getattr(exc, "context", None)
    detail = f"{problem} ({context})" if context else problem
    return f"{where}: YAML syntax error: {detail}"


def from_mapping(cls: type[T], data: Mapping[str, Any] | None, path: str = "") -> T:
    """Build dataclass ``cls`` from ``data``, defaults filling what ``data`` leaves out."""
    return _override(cls, None, data or {}, path)


def replace(config: T, data: Mapping[str, Any], path: str = "") -> T:
    """A copy of ``config`` with (possibly nested) values from ``data`` applied, validated."""
    return _override(type(config), config, data, path)


def from_yaml(cls: type[T], path: str | Path) -> T:
    """Build dataclass ``cls`` from a YAML preset."""
    return from_mapping(cls, load_yaml(path), path="")


def to_dict(config: Any) -> dict[str, Any]:
    """Plain nested dict of a config (tuples as lists), ready for YAML/JSON dumping."""

    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        if isinstance(value, Mapping):
            return {k: plain(v) for k, v in value.items()}
        return value

    return plain(config)


def _override(cls: type[T], base: T | None, data: Mapping[str, Any], path: str) -> T:
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path or '<root>'}: expected a mapping, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}." if path else ""
        raise ConfigError(
            f"unknown config key(s) {', '.join(where + str(k) for k in unknown)}; "
            f"valid keys{' under ' + path if path else ''}: {', '.join(sorted(fields))}"
        )
    values: dict[str, Any] = {}
    for name, value in data.items():
        key_path = f"{path}.{name}" if path else name
        current = getattr(base, name) if base is not None else None
        values[name] = _coerce(hints[name], value, key_path, current)
    try:
        if base is None:
            return cls(**values)
        return dataclasses.replace(base, **values)
    except ConfigError as exc:
        if exc.key is not None and path:
            raise ConfigError.at(f"{path}.{exc.key}", exc.reason or str(exc)) from exc
        if path and not str(exc).startswith(path):
            raise ConfigError(f"{path}: {exc}") from exc
        raise
    except (TypeError, ValueError) as exc:  # a __post_init__ of a config that raises its own
        raise ConfigError(f"{path or cls.__name__}: {exc}") from exc


def _coerce(hint: Any, value: Any, path: str, current: Any) -> Any:
    """Check ``value`` against the type hint, converting YAML lists to tuples."""
    origin = typing.get_origin(hint)
    args = typing.get_args(hint)
    if origin is typing.Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in (a for a in args if a is not type(None)):
            try:
                return _coerce(arg, value, path, current)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(f"{path}: {value!r} matches none of {hint}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{path}: {value!r} is not one of {list(args)}")
        return value
    if dataclasses.is_dataclass(hint):
        if current is not None:
            return _override(hint, current, value, path)
        return _override(hint, None, value, path)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{path}: expected a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(args[0], v, f"{path}[{i}]", None) for i, v in enumerate(value))
        if not args:
            return tuple(value)
        if len(args) != len(value):
            raise ConfigError(f"{path}: expected {len(args)} items, got {len(value)}")
        return tuple(
            _coerce(a, v, f"{path}[{i}]", None)
            for i, (a, v) in enumerate(zip(args, value, strict=True))
        )
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{path}: expected a mapping, got {type(value).__name__}")
        return dict(value)
    if hint is Any:
        return value
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: expected a number, got {value!r}")
        if not math.isfinite(value):
            raise ConfigError(f"{path}: must be a finite number, got {value!r}")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: expected an integer, got {value!r}")
        return value
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{path}: expected true/false, got {value!r}")
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: expected a string, got {value!r}")
        return value
    if isinstance(hint, type) and not isinstance(value, hint):
        raise ConfigError(f"{path}: expected {hint.__name__}, got {type(value).__name__}")
    return value
