"""Whether a run stayed on the stroke: the end stops and the soft limits, read from the samples.

A position loop that drives the rod into an end stop (0 or the 200 mm stroke) or out of [SOFT_MIN, SOFT_MAX]
has not done what the paper's tables measure, whatever its rise time says: on a rig that is a rod hitting
the cylinder's cap. The report reads it from the recorded position, never from the firmware's own view (a
board may or may not latch its SOFT_LIMIT fault; the latch, when the samples show one, is named beside).

Pure functions of arrays and a register snapshot; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from protocol.constants import POSITION_COUNT_MM, STROKE_COUNTS, FaultBit

STROKE_MM: float = STROKE_COUNTS * POSITION_COUNT_MM
"""The stroke, 200 mm (protocol/constants.py): the end stops are at 0 and here."""

END_STOP_MARGIN_MM: float = 0.5
"""A sample this close to 0 or to the stroke counts as the rod at an end stop (the encoder reads the cap
within a fraction of a millimetre: the stop's rubber and the rod's deceleration into it)."""

DEFAULT_SOFT_MIN_MM: float = 2.0
DEFAULT_SOFT_MAX_MM: float = 198.0
"""SOFT_MIN / SOFT_MAX at their power-on values, used when a run's register snapshot lacks them."""


@dataclass(frozen=True)
class StrokeReading:
    """Where one run's rod went, against the end stops and the soft limits it ran with."""

    position_min_mm: float
    position_max_mm: float
    soft_min_mm: float
    soft_max_mm: float
    low_stop_samples: int
    """Samples within END_STOP_MARGIN_MM of 0 (the retracted end stop)."""
    high_stop_samples: int
    """Samples within END_STOP_MARGIN_MM of the stroke (the extended end stop)."""
    outside_soft_samples: int
    """Samples below SOFT_MIN or above SOFT_MAX."""
    first_violation_s: float
    """Time of the first such sample (NaN when there is none)."""
    soft_limit_fault_s: float
    """Time of the first sample with the SOFT_LIMIT fault latched (NaN when none)."""

    @property
    def end_stop_samples(self) -> int:
        """Samples at either end stop."""
        return self.low_stop_samples + self.high_stop_samples

    @property
    def ok(self) -> bool:
        """True when the rod stayed off the end stops and within the soft limits."""
        return self.end_stop_samples == 0 and self.outside_soft_samples == 0

    def short(self) -> str:
        """One table cell: ok or what was hit, with the range the rod covered."""
        span = f"{self.position_min_mm:.2f}-{self.position_max_mm:.2f} mm"
        if self.ok:
            return f"ok ({span})"
        hit = []
        if self.low_stop_samples:
            hit.append("end stop at 0 mm")
        if self.high_stop_samples:
            hit.append(f"end stop at {STROKE_MM:g} mm")
        if self.position_min_mm < self.soft_min_mm:
            hit.append("below SOFT_MIN")
        if self.position_max_mm > self.soft_max_mm:
            hit.append("above SOFT_MAX")
        return f"FAIL: {', '.join(hit)} ({span})"

    def reason(self) -> str:
        """What went wrong, in words ("" when nothing did)."""
        parts = []
        if self.low_stop_samples:
            parts.append(
                f"reached the end stop at 0 mm (lowest {self.position_min_mm:.2f} mm; "
                f"{self.low_stop_samples} samples at or below {END_STOP_MARGIN_MM:g} mm)"
            )
        if self.high_stop_samples:
            parts.append(
                f"reached the end stop at {STROKE_MM:g} mm (highest {self.position_max_mm:.2f} mm; "
                f"{self.high_stop_samples} samples at or above {STROKE_MM - END_STOP_MARGIN_MM:g} mm)"
            )
        if self.outside_soft_samples:
            sides = []
            lo, hi = self.position_min_mm, self.position_max_mm
            if lo < self.soft_min_mm:
                sides.append(f"below SOFT_MIN {self.soft_min_mm:g} mm (down to {lo:.2f} mm)")
            if hi > self.soft_max_mm:
                sides.append(f"above SOFT_MAX {self.soft_max_mm:g} mm (up to {hi:.2f} mm)")
            count = self.outside_soft_samples
            parts.append(f"left the soft limits: {' and '.join(sides)} for {count} samples")
        if parts and math.isfinite(self.first_violation_s):
            parts.append(f"first at {self.first_violation_s:.2f} s")
        if math.isfinite(self.soft_limit_fault_s):
            parts.append(f"SOFT_LIMIT fault latched at {self.soft_limit_fault_s:.2f} s")
        return "; ".join(parts)

    def as_dict(self) -> dict[str, object]:
        return {
            "ok": self.ok,
            "position_min_mm": self.position_min_mm,
            "position_max_mm": self.position_max_mm,
            "soft_min_mm": self.soft_min_mm,
            "soft_max_mm": self.soft_max_mm,
            "low_stop_samples": self.low_stop_samples,
            "high_stop_samples": self.high_stop_samples,
            "outside_soft_samples": self.outside_soft_samples,
            "first_violation_s": self.first_violation_s,
            "soft_limit_fault_s": self.soft_limit_fault_s,
            "reason": self.reason(),
        }


def stroke_reading(
    time_s: ArrayLike,
    position_mm: ArrayLike,
    registers: Mapping[str, float],
    faults: ArrayLike | None = None,
) -> StrokeReading:
    """The end stops and soft limits of one record (``registers``: the snapshot the run started with)."""
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(position_mm, dtype=float)
    soft_min = float(registers.get("SOFT_MIN", DEFAULT_SOFT_MIN_MM))
    soft_max = float(registers.get("SOFT_MAX", DEFAULT_SOFT_MAX_MM))
    low = x <= END_STOP_MARGIN_MM
    high = x >= STROKE_MM - END_STOP_MARGIN_MM
    outside = (x < soft_min) | (x > soft_max)
    bad = np.flatnonzero(low | high | outside)
    latched = math.nan
    if faults is not None:
        f = np.asarray(faults, dtype=np.int64)
        hit = np.flatnonzero(f & int(FaultBit.SOFT_LIMIT))
        if hit.size and f.size == t.size:
            latched = float(t[hit[0]])
    return StrokeReading(
        position_min_mm=float(x.min()) if x.size else math.nan,
        position_max_mm=float(x.max()) if x.size else math.nan,
        soft_min_mm=soft_min,
        soft_max_mm=soft_max,
        low_stop_samples=int(np.count_nonzero(low)),
        high_stop_samples=int(np.count_nonzero(high)),
        outside_soft_samples=int(np.count_nonzero(outside)),
        first_violation_s=float(t[bad[0]]) if bad.size else math.nan,
        soft_limit_fault_s=latched,
    )
