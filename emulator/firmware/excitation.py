"""The board's own identification signals: a PRBS from a maximal-length LFSR, and a square wave.

Generated on the board, one value per tick, so the input timing of an identification experiment is exact
(the paper: square wave for the position model, PRBS for the force model, section 2). Both start at phase 0
on the tick the excitation mode is entered and return raw PWM duties (no dead-zone compensation; the board
applies only the PWM limit).

PRBS: a Fibonacci LFSR of ``bits`` = n stages (2..16) with the feedback polynomial of
``protocol.firmware.PRBS_TAPS[n]`` (primitive, so the sequence has the maximal period 2^n - 1). Each step
outputs bit 0 of the register, then shifts right and feeds the XOR of the tapped stages into stage n-1
(stage n - t for each polynomial exponent t). The output bit is held for ``hold`` ticks; bit 1 gives
offset + amplitude, bit 0 gives offset - amplitude. Any nonzero seed (taken modulo 2^n) gives a cyclic shift
of the same m-sequence.

Square wave of ``period`` P ticks with ``high_ticks`` H (0 < H < P): offset + amplitude on the ticks t
(counted from the mode entry) with (t mod P) < H, offset - amplitude on the other P - H ticks of each period.
H = 0 is the symmetric wave, H = P - floor(P / 2) (for odd P the high half is one tick longer). An
asymmetric H lets a full-duty wave stay balanced on a rod that extends faster than it retracts: its mean
drift over a period, H v_ext - (P - H) v_ret, is zero for H / (P - H) = v_ret / v_ext.
"""

from __future__ import annotations

from typing import Final

from protocol.firmware import PRBS_TAPS, prbs_feedback_mask

_SILENT_PRBS: Final = (1, min(PRBS_TAPS), 1, 0, 0)
"""PrbsGenerator parameters (seed, bits, hold, amplitude, offset) of a generator that only outputs 0."""
_SILENT_SQUARE: Final = (2, 0, 0, 0)
"""SquareGenerator parameters (period, amplitude, offset, high ticks) of a generator that only outputs 0."""


def prbs_mask(bits: int) -> int:
    """Mask of an n-stage register, 2^n - 1."""
    return (1 << bits) - 1


_FEEDBACK_MASKS: Final = {bits: prbs_feedback_mask(bits) for bits in PRBS_TAPS}
"""The feedback masks, computed once: a generator is re-armed on the tick that enters excitation."""


def feedback_mask(bits: int) -> int:
    """:func:`protocol.firmware.prbs_feedback_mask`, from the table computed once."""
    try:
        return _FEEDBACK_MASKS[bits]
    except KeyError:
        return prbs_feedback_mask(bits)  # raises the ValueError naming the range


def prbs_seed_valid(seed: int, bits: int) -> bool:
    """A seed starts the LFSR iff it is nonzero modulo 2^n (the all-zero state never leaves itself)."""
    return (seed & prbs_mask(bits)) != 0


class PrbsGenerator:
    """PRBS duty, one value per tick (see module doc).

    Built once (a firmware has no allocator), re-armed by :meth:`start` on each mode entry and silenced by
    :meth:`stop`.
    """

    __slots__ = ("_feedback", "_high", "_hold", "_level", "_low", "_remaining", "_state", "_top")

    def __init__(self, seed: int, bits: int, hold_ticks: int, amplitude_pwm: int, offset_pwm: int) -> None:
        self.start(seed, bits, hold_ticks, amplitude_pwm, offset_pwm)

    @classmethod
    def silent(cls) -> PrbsGenerator:
        """A generator in the state :meth:`stop` leaves."""
        return cls(*_SILENT_PRBS)

    def start(self, seed: int, bits: int, hold_ticks: int, amplitude_pwm: int, offset_pwm: int) -> None:
        """Restart at phase 0 with these parameters (raises ValueError for a seed or hold that cannot run)."""
        feedback = feedback_mask(bits)
        if not prbs_seed_valid(seed, bits):
            raise ValueError(
                f"PRBS_SEED {seed:#x} is zero in the low {bits} bits (PRBS_BITS): the LFSR would stall"
            )
        if hold_ticks < 1:
            raise ValueError(f"PRBS_HOLD must be >= 1 tick, got {hold_ticks}")
        self._feedback = feedback
        self._top = bits - 1
        self._state = seed & prbs_mask(bits)
        self._hold = hold_ticks
        self._remaining = 0
        self._high = offset_pwm + amplitude_pwm
        self._low = offset_pwm - amplitude_pwm
        self._level = self._low

    def stop(self) -> None:
        """Silent (every value 0) until started again: the shortest register, amplitude 0 around 0."""
        self.start(*_SILENT_PRBS)

    def next_bit(self) -> int:
        """Output bit 0 of the register and advance the LFSR one step (no hold)."""
        state = self._state
        bit = state & 1
        self._state = (state >> 1) | (((state & self._feedback).bit_count() & 1) << self._top)
        return bit

    def next_pwm(self) -> int:
        """The duty for this tick, then advance one tick."""
        if self._remaining == 0:
            self._level = self._high if self.next_bit() else self._low
            self._remaining = self._hold
        self._remaining -= 1
        return self._level


def square_high_ticks(period_ticks: int, high_ticks: int) -> int:
    """Ticks at the high level per period: ``high_ticks``, or P - floor(P / 2) when it is 0 (symmetric).

    Raises ValueError naming the register when P < 2 or H >= P (a wave with no low level).
    """
    if period_ticks < 2:
        raise ValueError(f"SQUARE_PERIOD must be >= 2 ticks, got {period_ticks}")
    if high_ticks < 0 or high_ticks >= period_ticks:
        raise ValueError(
            f"SQUARE_HIGH_TICKS must be 0 (half) or 1..SQUARE_PERIOD - 1 = {period_ticks - 1}, "
            f"got {high_ticks}"
        )
    return high_ticks if high_ticks else period_ticks - period_ticks // 2


def square_valid(period_ticks: int, high_ticks: int) -> bool:
    """The (SQUARE_PERIOD, SQUARE_HIGH_TICKS) pair gives a wave with both levels: P >= 2, 0 <= H < P."""
    return period_ticks >= 2 and 0 <= high_ticks < period_ticks


class SquareGenerator:
    """Square-wave duty, one value per tick (see module doc).

    Built once, re-armed by :meth:`start` on each mode entry and silenced by :meth:`stop`.
    """

    __slots__ = ("_high", "_high_ticks", "_low", "_period", "_phase")

    def __init__(self, period_ticks: int, amplitude_pwm: int, offset_pwm: int, high_ticks: int = 0) -> None:
        self.start(period_ticks, amplitude_pwm, offset_pwm, high_ticks)

    @classmethod
    def silent(cls) -> SquareGenerator:
        """A generator in the state :meth:`stop` leaves."""
        return cls(*_SILENT_SQUARE)

    def start(self, period_ticks: int, amplitude_pwm: int, offset_pwm: int, high_ticks: int = 0) -> None:
        """Restart at phase 0 with these parameters (raises ValueError for a wave without both levels)."""
        self._high_ticks = square_high_ticks(period_ticks, high_ticks)
        self._period = period_ticks
        self._phase = 0
        self._high = offset_pwm + amplitude_pwm
        self._low = offset_pwm - amplitude_pwm

    def stop(self) -> None:
        """Silent (every value 0) until started again: the shortest period, amplitude 0 around 0."""
        self.start(*_SILENT_SQUARE)

    def next_pwm(self) -> int:
        """The duty for this tick, then advance one tick."""
        phase = self._phase
        level = self._high if phase < self._high_ticks else self._low
        phase += 1
        self._phase = 0 if phase == self._period else phase
        return level
