"""Tick lateness: how long after its deadline each device tick started, and the missed ticks.

Lateness_k = t_start,k - deadline_k (seconds, >= 0 up to the clock's resolution). A tick is *missed*
when it starts a whole period or more after its deadline, i.e. after the next tick was already due (the
emulator then runs it late rather than skipping it: device time never jumps, see schedule.py). The
recorder keeps the last :data:`LATENESS_HISTORY_TICKS` samples for percentiles in a
preallocated array (no allocation per tick), plus the running maximum and counts over the whole run.
"""

from __future__ import annotations

import math
from array import array
from dataclasses import dataclass

LATENESS_HISTORY_TICKS: int = 1 << 20
"""Tick lateness samples kept for percentiles (a ring; about 3 hours at 100 Hz)."""


@dataclass(frozen=True, slots=True)
class LatenessSummary:
    """Lateness statistics of a run, in milliseconds (percentiles over the kept history)."""

    ticks: int
    missed_ticks: int
    p50_ms: float
    p99_ms: float
    max_ms: float


def percentile(sorted_values: list[float], q: float) -> float:
    """The q-quantile (0 <= q <= 1) of ascending ``sorted_values`` by the nearest-rank method:
    the value at rank ceil(q * n) (1-based); NaN for no values."""
    if not 0.0 <= q <= 1.0:
        raise ValueError(f"quantile must be within 0..1, got {q}")
    n = len(sorted_values)
    if n == 0:
        return math.nan
    rank = max(1, math.ceil(q * n))
    return sorted_values[rank - 1]


class LatenessRecorder:
    """Records each tick's lateness (seconds); ``last_s``/``max_s`` feed the lateness registers."""

    __slots__ = ("_history", "_next", "count", "last_s", "max_s", "missed")

    def __init__(self, capacity: int = LATENESS_HISTORY_TICKS) -> None:
        if capacity <= 0:
            raise ValueError(f"lateness history capacity must be > 0, got {capacity}")
        self._history = array("d", bytes(8 * capacity))
        self._next = 0
        self.count = 0
        self.missed = 0
        self.last_s = 0.0
        self.max_s = 0.0

    def record(self, lateness_s: float, period_s: float) -> None:
        """Add one tick that started ``lateness_s`` after its deadline (the period says if it was missed)."""
        if lateness_s < 0.0:
            lateness_s = 0.0
        history = self._history
        history[self._next] = lateness_s
        self._next = (self._next + 1) % len(history)
        self.count += 1
        self.last_s = lateness_s
        if lateness_s > self.max_s:
            self.max_s = lateness_s
        if lateness_s >= period_s:
            self.missed += 1

    def add_missed(self, n_ticks: int) -> None:
        """Count deadlines given up when the schedule was re-anchored."""
        self.missed += n_ticks

    def reset(self) -> None:
        """Forget everything recorded (e.g. after a warm-up)."""
        self._next = 0
        self.count = 0
        self.missed = 0
        self.last_s = 0.0
        self.max_s = 0.0

    def samples_s(self) -> list[float]:
        """The kept lateness samples (seconds), oldest first."""
        kept = min(self.count, len(self._history))
        if self.count <= len(self._history):
            return self._history[:kept].tolist()
        return (self._history[self._next :] + self._history[: self._next]).tolist()

    def summary(self) -> LatenessSummary:
        """p50, p99 and max lateness (ms) and the missed ticks."""
        values = sorted(self.samples_s())
        return LatenessSummary(
            ticks=self.count,
            missed_ticks=self.missed,
            p50_ms=percentile(values, 0.50) * 1e3,
            p99_ms=percentile(values, 0.99) * 1e3,
            max_ms=self.max_s * 1e3,
        )
