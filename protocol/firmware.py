"""What the boards' two firmwares share beyond the wire format: identity, safety thresholds, PRBS polynomials.

The Python firmware (``emulator/firmware``, ``emulator/bus``) imports these; the C firmware (``firmware/``)
gets them from the generated ``pneumo_tables.h`` / ``pneumo_tables.c`` (``protocol.c_tables``), so a
threshold or a polynomial is changed here once and both firmwares follow.
"""

from __future__ import annotations

from fractions import Fraction
from typing import Final

from protocol.constants import (
    FORCE_ADC_OFFSET_N,
    FORCE_ADC_SLOPE_N,
    FORCE_UNIT_N,
    KI_SCALE,
    KS_SCALE,
    POSITION_COUNT_MM,
    TICK_PERIOD_S,
    Capability,
)

FIRMWARE_VERSION: Final[tuple[int, int, int]] = (1, 0, 0)
"""Firmware version (major, minor, patch) of the actuator and bridge firmware, reported by IdentifyReply."""

BOARD_ID_BASE: Final = 0x5045_0000
"""An emulated device's BOARD_ID is this plus its I2C address ("PE" for pneumo emulator)."""

BOARD_CAPABILITIES: Final = (
    Capability.POSITION_PFC
    | Capability.FORCE_PFC
    | Capability.COMPLIANCE
    | Capability.EXCITATION
    | Capability.OFFSET_FREE
    | Capability.NV_STORE
    | Capability.SIMULATED
)
"""What an emulated actuator board announces in IdentifyReply / CAPABILITIES."""

BRIDGE_CAPABILITIES: Final = (
    Capability.TELEMETRY | Capability.SYNC_WRITE | Capability.TIME_MODES | Capability.SIMULATED
)
"""What the emulated bridge announces."""

FIXTURE_CAPABILITIES: Final = Capability.FIXTURE | Capability.SIMULATED
"""What the fixture announces."""

MS_PER_TICK: Final = round(TICK_PERIOD_S * 1000)
"""Milliseconds per device tick (WATCHDOG_MS is counted in whole ticks, rounded up)."""

ENCODER_JUMP_COUNTS: Final = 3000
"""An encoder change of more than 30 mm in one 10 ms tick (3 m/s) is a sensor fault. The limit must lie above
the fastest physical motion, which is not the steady meter-out speed (about 0.15 m/s) but a full-PWM reversal
or a lunge out of vented chambers: the default plant reaches 0.85 m/s in the valve calibration's run-ups, and
plants within docs/plant.md's ranges up to 1.5 m/s (a 20 mm bore at 8 bar with little friction), which a
limit of 1 m/s latched as SENSOR; 3 m/s keeps twice that margin and still catches a glitch of the counter."""

STALL_TICKS: Final = 20
"""Ticks without an encoder change, with the duty beyond the dead zone, before STATUS shows STALLED."""

PRBS_TAPS: Final[dict[int, tuple[int, ...]]] = {
    2: (2, 1),
    3: (3, 2),
    4: (4, 3),
    5: (5, 3),
    6: (6, 5),
    7: (7, 6),
    8: (8, 6, 5, 4),
    9: (9, 5),
    10: (10, 7),
    11: (11, 9),
    12: (12, 11, 10, 4),
    13: (13, 12, 11, 8),
    14: (14, 13, 12, 2),
    15: (15, 14),
    16: (16, 15, 13, 4),
}
"""Exponents of a primitive feedback polynomial x^n + ... + 1 per LFSR length n (the common tables of maximal
LFSRs, e.g. Xilinx XAPP052); each gives the maximal period 2^n - 1 (checked by tests/firmware)."""


def prbs_feedback_mask(bits: int) -> int:
    """Bit mask of the LFSR stages XOR-ed into the feedback: stage n - t for each exponent t of
    PRBS_TAPS[n] (ValueError for a length without taps)."""
    try:
        taps = PRBS_TAPS[bits]
    except KeyError:
        raise ValueError(f"PRBS_BITS must be {min(PRBS_TAPS)}..{max(PRBS_TAPS)}, got {bits}") from None
    mask = 0
    for tap in taps:
        mask |= 1 << (bits - tap)
    return mask


# --- exact integer units of the force law ---------------------------------------------------------------
# With the register scales every term of eq (40)-(42) is a whole number of a small unit, so both firmwares
# compute the compliance law, the force limit and the deadband in integers, with no rounding at all.


def _exact(value: Fraction, what: str) -> int:
    if value.denominator != 1:
        raise ImportError(f"{what} is not a whole number ({value}): the exact integer law needs new units")
    return int(value)


_E4: Final = Fraction(1, 10_000)
_E7: Final = Fraction(1, 10_000_000)
FORCE_E4_OFFSET: Final = _exact(Fraction(str(FORCE_ADC_OFFSET_N)) / _E4, "eq (40) offset in 1e-4 N")
"""Eq (40) in units of 1e-4 N: force = FORCE_E4_OFFSET - FORCE_E4_SLOPE n_p, exactly."""
FORCE_E4_SLOPE: Final = _exact(Fraction(str(FORCE_ADC_SLOPE_N)) / _E4, "eq (40) slope in 1e-4 N")
E4_PER_FORCE_UNIT: Final = _exact(Fraction(str(FORCE_UNIT_N)) / _E4, "a force register count in 1e-4 N")
"""1e-4 N per count of the force registers (0.01 N): FORCE_LIMIT against eq (40)."""
N7_PER_FORCE_E4: Final = _exact(_E4 / _E7, "1e-4 N in 1e-7 N")
N7_PER_FORCE_UNIT: Final = _exact(Fraction(str(FORCE_UNIT_N)) / _E7, "0.01 N in 1e-7 N")
"""1e-7 N per count of the force registers: the compliance bounds, and the telemetry setpoint's unit."""
N7_PER_KS_ERROR: Final = _exact(
    Fraction(str(KS_SCALE)) * Fraction(str(POSITION_COUNT_MM)) / _E7, "one KS count times one encoder count"
)
"""ks e of eq (41) in 1e-7 N per (KS count x encoder count of error)."""
N7_PER_KI_ERROR: Final = _exact(
    Fraction(str(KI_SCALE)) * Fraction(str(TICK_PERIOD_S)) * Fraction(str(POSITION_COUNT_MM)) / _E7,
    "one KI count times Ts times one encoder count",
)
"""kI Ts e of eq (42) in 1e-7 N per (KI count x encoder count of error)."""


def force_e4(adc: int) -> int:
    """Eq (40) exactly: the force of ADC count n_p in 1e-4 N."""
    return FORCE_E4_OFFSET - FORCE_E4_SLOPE * adc


def round_half_away(numerator: int, denominator: int) -> int:
    """numerator / denominator (denominator > 0) to the nearest integer, halves away from zero."""
    magnitude = (abs(numerator) * 2 + denominator) // (2 * denominator)
    return -magnitude if numerator < 0 else magnitude
