"""Safety supervision of one actuator board: host watchdog, soft stroke limits, force limit, sensor checks.

All time is counted in device ticks (Ts = 0.01 s), never wall time, so a run is the same in real-time,
accelerated and lockstep device time. What the board does with a trip (mode forced to idle, valves closed,
fault latched in FAULTS until CLEAR_FAULTS, active modes refused with FAULT_ACTIVE meanwhile) is in
:mod:`emulator.firmware.board`; this module only decides *whether* something tripped.
"""

from __future__ import annotations

from typing import Final

from protocol.constants import FORCE_ADC_MAX, FORCE_ADC_MIN, FaultBit
from protocol.firmware import E4_PER_FORCE_UNIT, ENCODER_JUMP_COUNTS, MS_PER_TICK, STALL_TICKS

BLOCKING_FAULTS: Final = int(FaultBit.WATCHDOG | FaultBit.SOFT_LIMIT | FaultBit.FORCE_LIMIT | FaultBit.SENSOR)
"""Latched faults that refuse active modes (FAULT_ACTIVE) until cleared; OVERRUN is only a warning."""


def watchdog_ticks(watchdog_ms: int) -> int:
    """WATCHDOG_MS in whole ticks, rounded up (0 = watchdog off)."""
    if watchdog_ms <= 0:
        return 0
    return -(-watchdog_ms // MS_PER_TICK)


class Watchdog:
    """Host-link watchdog, armed while the mode is not idle.

    :meth:`feed` is called for every valid host frame (frames arrive between ticks). :meth:`tick` is called
    once per tick: while armed it counts the ticks since the last feed and trips on the first tick more than
    N = ceil(WATCHDOG_MS / 10 ms) ticks after it, i.e. the first tick at least WATCHDOG_MS of device time
    after the frame whatever the frame's phase within its tick. Disarmed (idle, or WATCHDOG_MS = 0) it holds
    the count at zero, so arming starts a full period.
    """

    __slots__ = ("_count", "timeout_ticks")

    def __init__(self, watchdog_ms: int) -> None:
        self._count = 0
        self.timeout_ticks = watchdog_ticks(watchdog_ms)

    def configure(self, watchdog_ms: int) -> None:
        """New timeout from WATCHDOG_MS; the count restarts."""
        self.timeout_ticks = watchdog_ticks(watchdog_ms)
        self._count = 0

    def feed(self) -> None:
        """A valid host frame arrived."""
        self._count = 0

    def tick(self, armed: bool) -> bool:
        """Advance one tick; True when the watchdog trips now (the count then restarts)."""
        if not armed or self.timeout_ticks == 0:
            self._count = 0
            return False
        self._count += 1
        if self._count > self.timeout_ticks:
            self._count = 0
            return True
        return False


def force_limit_exceeded(force_e4: int, force_limit_raw: int) -> bool:
    """|force| > FORCE_LIMIT, exactly: the force by eq (40) in 1e-4 N (:func:`protocol.firmware.force_e4`)
    against the raw limit in 0.01 N (a limit of 0 disables the check)."""
    limit = force_limit_raw * E4_PER_FORCE_UNIT
    return force_limit_raw > 0 and (force_e4 > limit or force_e4 < -limit)


def soft_limit_violated(
    position_counts: int, duty_pwm: float, soft_min_counts: int, soft_max_counts: int
) -> bool:
    """The rod is outside [SOFT_MIN, SOFT_MAX] and the duty drives it further out (+PWM extends).

    A duty back towards the stroke is not a violation, so an active mode can bring the rod back from beyond
    a soft limit (e.g. after it sank to the end stop while idle).
    """
    return (position_counts < soft_min_counts and duty_pwm < 0) or (
        position_counts > soft_max_counts and duty_pwm > 0
    )


def soft_limit_left(inside_since_entry: bool, at_soft_limit: bool) -> bool:
    """Position mode left the soft stroke: the rod is outside [SOFT_MIN, SOFT_MAX] after it has been inside
    since the mode started, whatever the duty does now.

    A position loop that overshoots past a soft limit is already pushing back when the rod gets there, so
    :func:`soft_limit_violated` alone would never see it (an overshoot to the end stop went unnoticed). A
    position mode entered with the rod outside may still bring it back in (a duty towards the stroke);
    once inside, leaving again latches SOFT_LIMIT.
    """
    return inside_since_entry and at_soft_limit


def sensor_fault(position_counts: int, previous_counts: int, force_count: int) -> bool:
    """Implausible sensor reading: the force ADC at a rail of its 11-bit range, or the encoder jumping by
    more than ENCODER_JUMP_COUNTS in one tick (faster than the actuator can move)."""
    if force_count <= FORCE_ADC_MIN or force_count >= FORCE_ADC_MAX:
        return True
    jump = position_counts - previous_counts
    return jump > ENCODER_JUMP_COUNTS or jump < -ENCODER_JUMP_COUNTS


class StallDetector:
    """STALLED status: the encoder has not changed for STALL_TICKS ticks while the duty is beyond the dead
    zone (the rod is clamped or blocked). A live status, not a fault."""

    __slots__ = ("_count", "_last_counts")

    def __init__(self) -> None:
        self._count = 0
        self._last_counts = 0

    def reset(self) -> None:
        """Power-up state: nothing counted."""
        self._count = 0
        self._last_counts = 0

    def update(self, position_counts: int, duty_pwm: float, deadzone_pwm: int) -> bool:
        """Feed one tick's encoder reading and the duty applied; True while stalled."""
        if position_counts != self._last_counts or abs(duty_pwm) <= deadzone_pwm:
            self._count = 0
        elif self._count < STALL_TICKS:
            self._count += 1
        self._last_counts = position_counts
        return self._count >= STALL_TICKS
