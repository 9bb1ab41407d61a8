"""Declared parameters of an experiment kind and their validation (types, units, ranges, tick grid)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

from protocol.constants import TICK_PERIOD_S

TICK_GRID_TOLERANCE: float = 1e-6
"""A time in a campaign file may be off the device tick grid by this fraction of a tick (float noise)."""

ParamType = Literal["float", "int", "float_list", "seconds"]
"""``seconds`` is a float that must be a whole number of device ticks (Ts = 0.01 s)."""


class ParamError(ValueError):
    """A parameter is missing, of the wrong type or out of range; ``key`` names it."""

    def __init__(self, key: str, reason: str) -> None:
        self.key = key
        self.reason = reason
        super().__init__(f"{key}: {reason}")


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One parameter: its type, unit, inclusive range and default (``None``: required)."""

    name: str
    type: ParamType
    unit: str
    minimum: float
    maximum: float
    doc: str
    default: Any = None
    sweepable: bool = False
    """May be given as a list of values: the experiment then runs once per value (a sweep)."""
    min_items: int = 1
    """Fewest values of a ``float_list``."""


def seconds_to_ticks(seconds: float, key: str = "time") -> int:
    """Whole device ticks in ``seconds`` (Ts = 0.01 s); a time off the tick grid is refused."""
    exact = seconds / TICK_PERIOD_S
    ticks = round(exact)
    if abs(exact - ticks) > TICK_GRID_TOLERANCE:
        raise ParamError(key, f"{seconds!r} s is not a whole number of {TICK_PERIOD_S} s device ticks")
    return ticks


def _number(spec: ParamSpec, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ParamError(key, f"must be a number ({spec.unit}), got {type(value).__name__} {value!r}")
    if spec.type == "int" and not (isinstance(value, int) or float(value).is_integer()):
        raise ParamError(key, f"must be a whole number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ParamError(key, f"must be finite, got {value!r}")
    if not spec.minimum <= x <= spec.maximum:
        raise ParamError(key, f"must be within {spec.minimum:g}..{spec.maximum:g} {spec.unit}, got {value!r}")
    if spec.type == "seconds":
        seconds_to_ticks(x, key)
    return int(x) if spec.type == "int" else x


def check_value(spec: ParamSpec, key: str, value: Any) -> Any:
    """The value converted to its declared type, or :class:`ParamError` naming ``key`` and the reason."""
    if spec.type == "float_list":
        if not isinstance(value, list):
            raise ParamError(key, f"must be a list of numbers ({spec.unit}), got {type(value).__name__}")
        if len(value) < spec.min_items:
            raise ParamError(key, f"needs at least {spec.min_items} value(s), got {len(value)}")
        return tuple(_number(spec, f"{key}[{i}]", v) for i, v in enumerate(value))
    return _number(spec, key, value)


def check_params(
    specs: Mapping[str, ParamSpec], given: Mapping[str, Any], prefix: str
) -> tuple[dict[str, Any], tuple[str, tuple[Any, ...]] | None]:
    """Validate ``given`` against ``specs``: (typed values with defaults, the sweep or None).

    A sweepable parameter given as a list becomes the sweep ``(name, values)``; its entry in the typed
    values is the first value. At most one parameter may be swept. Unknown keys are refused.
    """
    for key in given:
        if key not in specs:
            known = ", ".join(sorted(specs))
            raise ParamError(f"{prefix}{key}", f"unknown parameter for this kind (known: {known})")
    values: dict[str, Any] = {}
    sweep: tuple[str, tuple[Any, ...]] | None = None
    for name, spec in specs.items():
        key = f"{prefix}{name}"
        if name not in given:
            if spec.default is None:
                raise ParamError(key, f"required ({spec.doc}, {spec.unit})")
            values[name] = spec.default
            continue
        raw = given[name]
        if spec.sweepable and isinstance(raw, list):
            if sweep is not None:
                raise ParamError(key, f"only one parameter may be swept, {sweep[0]} already is")
            if not raw:
                raise ParamError(key, "a sweep needs at least one value")
            swept = tuple(_number(spec, f"{key}[{i}]", v) for i, v in enumerate(raw))
            if len(set(swept)) != len(swept):
                raise ParamError(key, f"sweep values repeat: {list(swept)}")
            sweep = (name, swept)
            values[name] = swept[0]
        else:
            values[name] = check_value(spec, key, raw)
    return values, sweep
