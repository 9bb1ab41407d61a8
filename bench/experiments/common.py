"""Building blocks shared by the experiment kinds: parameter declarations and the setup phases."""

from __future__ import annotations

from bench.experiments import registers as reg
from bench.experiments.params import ParamError, ParamSpec, seconds_to_ticks
from bench.experiments.plan import Fixture, Step, Write
from protocol.constants import Mode

MAX_EXPERIMENT_PHASE_S: float = 3600.0
"""Longest phase (s) one experiment may ask for: a typo guard, one hour of device time."""

RELEASE_FORCE_S: float = 0.5
"""Clamped experiments end by holding 0 N this long before the clamp is released: a rod released under
load slams (60 N on the 0.25 kg piston is 240 m/s^2) and trips the encoder plausibility check."""

_POS_LO, _POS_HI = reg.engineering_range(reg.POSITION_SETPOINT)
_FORCE_LO, _FORCE_HI = reg.engineering_range(reg.FORCE_SETPOINT)


def position_param(name: str, doc: str, default: float | None = None) -> ParamSpec:
    """A rod position in mm within the POSITION_SETPOINT register's range (the stroke)."""
    return ParamSpec(name, "float", "mm", _POS_LO, _POS_HI, doc, default)


def positions_param(name: str, doc: str) -> ParamSpec:
    """A list of rod positions in mm (multistep levels)."""
    return ParamSpec(name, "float_list", "mm", _POS_LO, _POS_HI, doc)


def force_param(name: str, doc: str, default: float | None = None) -> ParamSpec:
    """A force in N within the FORCE_SETPOINT register's range."""
    return ParamSpec(name, "float", "N", _FORCE_LO, _FORCE_HI, doc, default)


def forces_param(name: str, doc: str) -> ParamSpec:
    """A list of forces in N (multistep levels)."""
    return ParamSpec(name, "float_list", "N", _FORCE_LO, _FORCE_HI, doc)


def seconds_param(name: str, doc: str, default: float | None = None, minimum: float = 0.0) -> ParamSpec:
    """A duration or instant in s, a whole number of device ticks."""
    return ParamSpec(name, "seconds", "s", minimum, MAX_EXPERIMENT_PHASE_S, doc, default)


def register_param(name: str, register: str, unit: str, doc: str, default: float | None = None) -> ParamSpec:
    """A number written to ``register``, within that register's engineering range."""
    lo, hi = reg.engineering_range(register)
    return ParamSpec(name, "float", unit, lo, hi, doc, default)


SETTLE = seconds_param(
    "settle_s", "time each setup phase is held before the next (not recorded)", 2.0, minimum=0.01
)
PRE = seconds_param("pre_s", "recorded time before the first step", 1.0)


def ticks(params: dict | object, name: str) -> int:
    """A ``*_s`` parameter as device ticks."""
    value = params[name]  # type: ignore[index]
    return seconds_to_ticks(float(value), name)


def require_before(params: dict | object, earlier: str, later: str) -> None:
    """Refuse unless ``params[earlier] < params[later]`` (both in s)."""
    a = float(params[earlier])  # type: ignore[index]
    b = float(params[later])  # type: ignore[index]
    if not a < b:
        raise ParamError(later, f"must be later than {earlier} ({a:g} s), got {b:g} s")


def check_step(params: dict | object, start: str, target: str, unit: str) -> None:
    """Refuse a step whose target equals its start, or whose record ends before the step."""
    p = params
    if p[target] == p[start]:  # type: ignore[index]
        raise ParamError(target, f"equals {start} ({p[start]:g} {unit}): no step")  # type: ignore[index]
    if not p["duration_s"] > p["pre_s"]:  # type: ignore[index]
        raise ParamError("duration_s", f"must exceed pre_s ({p['pre_s']:g} s) so the step is recorded")  # type: ignore[index]


def check_levels(params: dict | object, start: str, levels: str, unit: str) -> None:
    """Refuse a multistep in which a level repeats the one before it (a step of nothing)."""
    values = (params[start], *params[levels])  # type: ignore[index]
    for i in range(1, len(values)):
        if values[i] == values[i - 1]:
            raise ParamError(
                f"{levels}[{i - 1}]", f"repeats the previous level {values[i - 1]:g} {unit}: no step"
            )


def hold_position(tick: int, position_mm: float, *, clamped: bool = False) -> tuple[Step, ...]:
    """Setup: no payload, rod free (or left as asked), position PFC-O holding ``position_mm``."""
    return (
        Fixture(tick, payload_kg=0.0, clamped=clamped, label="no mass, rod free"),
        Write(tick, {reg.POSITION_SETPOINT: position_mm, reg.MODE: int(Mode.POSITION)}, "hold position"),
    )


def release_clamp(tick: int) -> tuple[Step, ...]:
    """End of a clamped experiment: force PFC-O to 0 N, then release the rod ``RELEASE_FORCE_S`` later."""
    return (
        Write(tick, {reg.FORCE_SETPOINT: 0.0, reg.MODE: int(Mode.FORCE)}, "force to zero"),
        Fixture(tick + seconds_to_ticks(RELEASE_FORCE_S), clamped=False, label="release rod"),
    )
