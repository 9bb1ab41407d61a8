"""Fixed-point <-> engineering conversion of register values: engineering = raw * scale."""

from __future__ import annotations

import math
from typing import Final

from protocol.constants import (
    FORCE_ADC_OFFSET_N,
    FORCE_ADC_SLOPE_N,
    FORCE_UNIT_N,
    POSITION_COUNT_MM,
    DeviceKind,
    ErrorCode,
    Mode,
)
from protocol.errors import RegisterError
from protocol.register_model import Register
from protocol.registers import require_raw, resolve


def quantize(value: float, scale: float) -> int:
    """Nearest integer count of ``scale`` in ``value``, ties away from zero (as C's lround)."""
    if not math.isfinite(value):
        raise ValueError(f"cannot quantize non-finite value {value!r}")
    q = value / scale
    return int(math.copysign(math.floor(abs(q) + 0.5), q))


def to_raw(register: str | Register, value: float, kind: DeviceKind = DeviceKind.ACTUATOR) -> int:
    """Engineering value (in the register's unit) -> raw integer, range-checked.

    Raises RegisterError(OUT_OF_RANGE) naming the register, the value and its engineering range.
    """
    reg = resolve(register, kind)
    try:
        raw = quantize(value, reg.scale)
    except ValueError as exc:
        raise RegisterError(ErrorCode.BAD_VALUE, f"{reg.name}: {exc}") from None
    if not reg.minimum <= raw <= reg.maximum:
        raise RegisterError(
            ErrorCode.OUT_OF_RANGE,
            f"{reg.name} = {value} {reg.unit} is outside [{reg.minimum * reg.scale:g}, "
            f"{reg.maximum * reg.scale:g}] {reg.unit} (raw {raw} outside [{reg.minimum}, {reg.maximum}])",
        )
    return raw


def to_engineering(register: str | Register, raw: int, kind: DeviceKind = DeviceKind.ACTUATOR) -> float:
    """Raw integer -> engineering value in the register's unit (range-checked)."""
    reg = resolve(register, kind)
    require_raw(reg, raw)
    return raw * reg.scale


def force_count_to_n(count: int) -> float:
    """Eq (40): force in N from the 11-bit ADC count n_p, Y = 104.9074 - 0.8437 n_p."""
    return FORCE_ADC_OFFSET_N - FORCE_ADC_SLOPE_N * count


def position_counts_to_mm(counts: int) -> float:
    """Encoder counts to mm (0.01 mm per count)."""
    return counts * POSITION_COUNT_MM


TELEMETRY_SETPOINT_SCALE: Final[dict[int, float]] = {
    Mode.POSITION: POSITION_COUNT_MM,
    Mode.FORCE: FORCE_UNIT_N,
    Mode.COMPLIANCE: FORCE_UNIT_N,
}
"""Unit of a telemetry board-sample's setpoint per mode: position mode its target (encoder counts), force mode
its setpoint and compliance mode its inner force reference r_F of eq (41)-(42) (0.01 N); other modes carry
the PWM, or 0, as is."""


TELEMETRY_SETPOINT_UNIT: Final[dict[int, str]] = {
    Mode.POSITION: "mm",
    Mode.FORCE: "N",
    Mode.COMPLIANCE: "N",
}
"""The engineering unit of a telemetry setpoint per mode (beside its scale above); other modes: PWM."""


def telemetry_setpoint(mode: int, raw: int) -> float:
    """A board-sample's setpoint in its mode's engineering unit (mm, N, or PWM as sent)."""
    scale = TELEMETRY_SETPOINT_SCALE.get(mode)
    return raw * scale if scale is not None else float(raw)
