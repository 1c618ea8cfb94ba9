"""Checks shared by every configuration of the project (detector, flowfield, mof_env, agents).

Each error names the field and its allowed range. Numbers may be Python or
numpy scalars (``np.float64``, ``np.int64``); booleans are never numbers.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, Mapping, Sequence, TypeVar

T = TypeVar("T")


def check_number(name: str, value: Any, low: float, high: float, *, low_open: bool = False,
                 allow_inf: bool = False) -> None:
    """Raise unless ``value`` is a number in [low, high] (or (low, high]), finite unless ``allow_inf``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    too_low = value <= low if low_open else value < low
    if math.isnan(value) or (math.isinf(value) and not allow_inf) or too_low or value > high:
        bracket = "(" if low_open else "["
        raise ValueError(f"{name} must lie in {bracket}{low}, {high}], got {value!r}")


def check_int(name: str, value: Any, low: int, high: float = math.inf, *, optional: bool = False) -> None:
    """Raise unless ``value`` is an integer (Python or numpy) in [low, high]; None passes when ``optional``."""
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must lie in [{low}, {high}], got {value}" if high < math.inf
                         else f"{name} must be at least {low}, got {value}")


def check_choice(name: str, value: Any, choices: Sequence[Any]) -> None:
    """Raise unless ``value`` is one of ``choices``."""
    if value not in choices:
        raise ValueError(f"{name} must be one of {list(choices)}, got {value!r}")


def check_bool(name: str, value: Any) -> None:
    """Raise unless ``value`` is a bool."""
    if not isinstance(value, bool):
        raise TypeError(f"{name} must be a bool, got {value!r}")


def check_point(name: str, value: Any) -> tuple[float, float]:
    """A finite (x, y) pair, or a clear error."""
    try:
        x, y = (float(v) for v in value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a pair (x, y) of numbers, got {value!r}") from None
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return (x, y)


def check_mount(name: str, mount: Any, size: int) -> None:
    """Raise unless ``mount`` is a tuple of ``size`` finite numbers (a mounting pose)."""
    if not (isinstance(mount, (tuple, list)) and len(mount) == size):
        raise ValueError(f"{name} must be a tuple of {size} numbers, got {mount!r}")
    for i, value in enumerate(mount):
        check_number(f"{name}[{i}]", value, -100.0, 100.0)


def from_mapping(cls: type[T], values: Mapping[str, Any] | T, nested: Mapping[str, type] | None = None) -> T:
    """Build the dataclass ``cls`` from a mapping (nested dataclass fields from sub-mappings, or None).

    Unknown keys raise an error listing the valid ones; an instance of ``cls`` is returned as is.
    """
    if isinstance(values, cls):
        return values
    if not isinstance(values, Mapping):
        raise TypeError(f"{cls.__name__} must be given as a mapping or a {cls.__name__}, got {type(values).__name__}")
    valid = [f.name for f in dataclasses.fields(cls)]  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(valid))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s) {unknown}; valid fields: {sorted(valid)}")
    kwargs = dict(values)
    for key, sub in (nested or {}).items():
        if kwargs.get(key) is not None:
            kwargs[key] = from_mapping(sub, kwargs[key], getattr(sub, "NESTED", None))
    return cls(**kwargs)


def merged(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``override``, recursing into values that are mappings on both sides."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merged(out[key], value)
        else:
            out[key] = value
    return out


__all__ = ["check_bool", "check_choice", "check_int", "check_mount", "check_number", "check_point", "from_mapping", "merged"]
