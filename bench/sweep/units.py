"""How a sweep's report writes a parameter's or a metric's value: its engineering unit, from its name.

Names carry their unit (the repository's rule: ``supply_pa``, ``bore_mm``, ``settling_s``); a register's
comes from the protocol's register table (``registers.KS`` is in N/mm). A quantity is shown in the unit a
person reads it in - a pressure in kPa, not 5.064e+05 Pa - with as many decimals as its resolution needs,
never in exponent notation. A time metric without a value (a step that never settled) is ``never``; any
other missing value ``n/a``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Final

from protocol.constants import DeviceKind
from protocol.registers import find_by_name


@dataclass(frozen=True, slots=True)
class Unit:
    """Show a value as ``value * scale`` with ``digits`` decimals, followed by ``label``."""

    label: str
    scale: float = 1.0
    digits: int = 3
    time: bool = False
    """A time metric: no value means the event never happened (a step that never settled)."""


SUFFIXES: Final[tuple[tuple[str, Unit], ...]] = (
    ("pwm_travel_per_s", Unit("PWM/s", digits=1)),
    ("_n_s_m", Unit("N s/m", digits=1)),
    ("_pwm_rms", Unit("PWM rms", digits=1)),
    ("_pa", Unit("kPa", 1e-3, 1)),
    ("_kpa", Unit("kPa", digits=1)),
    ("_mm", Unit("mm", digits=2)),
    ("_cm3", Unit("cm³", digits=2)),
    ("_kg", Unit("kg", digits=3)),
    ("_n", Unit("N", digits=2)),
    ("_s", Unit("s", digits=3, time=True)),
    ("_ms", Unit("ms", digits=1, time=True)),
    ("_pct", Unit("%", digits=2)),
    ("_pwm", Unit("PWM", digits=1)),
)
"""Name endings and their units, the first that matches wins (``_n_s_m`` before ``_n``, ``_per_s`` before
``_s``)."""
PLAIN: Final = Unit("", digits=0)
"""A name without a unit: 4 significant digits (:func:`number`, as for any unit)."""
REGISTERS_PREFIX: Final = "registers."


def unit_of(name: str) -> Unit:
    """The unit of a parameter or metric by its name (a register's by the register table)."""
    if name.startswith(REGISTERS_PREFIX):
        register = find_by_name(DeviceKind.ACTUATOR, name[len(REGISTERS_PREFIX) :])
        if register is not None and register.unit not in ("", "enum", "bits"):
            decimals = max(0, -math.floor(math.log10(register.scale))) if register.scale < 1 else 0
            return Unit(register.unit, digits=decimals)
        return PLAIN
    for suffix, unit in SUFFIXES:
        if name.endswith(suffix):
            return unit
    return PLAIN


def label(name: str) -> str:
    """The name with its display unit: ``plant.air.supply_pa (kPa)``."""
    unit = unit_of(name).label
    return f"{name} ({unit})" if unit else name


SIGNIFICANT: Final = 4
MAX_DECIMALS: Final = 6


def number(value: float, digits: int) -> str:
    """``value`` with at least ``digits`` decimals and :data:`SIGNIFICANT` significant digits (at most
    :data:`MAX_DECIMALS` decimals), never an exponent."""
    if value != 0 and math.isfinite(value):
        digits = max(digits, SIGNIFICANT - 1 - math.floor(math.log10(abs(value))))
    return f"{value:.{min(MAX_DECIMALS, max(0, digits))}f}"


def fmt(name: str, value: Any, *, with_unit: bool = True) -> str:
    """One value of ``name`` as the report prints it (module doc)."""
    unit = unit_of(name)
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "never" if unit.time else "n/a"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    if math.isinf(value):
        return "never" if unit.time else ("inf" if value > 0 else "-inf")
    # a count (a register of resolution 1, a number without a unit) that is whole is written whole
    exact = unit.scale == 1 and (isinstance(value, int) or (unit.digits == 0 and float(value).is_integer()))
    text = str(int(value)) if exact else number(value * unit.scale, unit.digits)
    return f"{text} {unit.label}" if with_unit and unit.label else text


def scaled(name: str, value: float) -> float:
    """``value`` in the display unit (for a plot's axis)."""
    return value * unit_of(name).scale
