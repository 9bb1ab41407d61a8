"""The static speed characteristic: the steady encoder speed of a free rod at a held open-loop duty.

The position model (eq 6) turns a PWM count into a speed (docs/paper.md, ARX models: its velocity gain); the
plant's speed at a duty is what the firmware's knee map inverts (emulator/firmware/actuation.py, "Valve
characteristic compensation"). One stroke per direction and duty crosses a measuring window in the middle
of the stroke; its speed is the least-squares slope of position against time over the samples of that
crossing (robust to encoder noise; lost samples only thin the fit). The slopes of the window's two halves
are kept beside it: when they differ, the rod was still accelerating and the window starts too early.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bench.calibration.deadzone import DIRECTION_NAMES
from bench.calibration.errors import CalibrationError

MIN_WINDOW_SAMPLES: int = 5
"""Fewest samples inside the window a speed is fitted from (and at least 3 in each half for the halves)."""


@dataclass(frozen=True)
class StrokeSpeed:
    """One stroke's steady speed in its direction (mm/s; positive when the rod moved the way the duty
    drives it), from ``samples`` samples inside ``window_mm``; the RMS residual of the line fit; the speeds
    over the first and the second half of the crossing (NaN with too few samples)."""

    direction: int
    duty_pwm: int
    speed_mm_s: float
    samples: int
    residual_mm: float
    window_mm: tuple[float, float]
    half_speeds_mm_s: tuple[float, float]


@dataclass(frozen=True)
class StrokeMissed:
    """A stroke that gave no speed, and why (it stalled, it did not cross the window in time)."""

    direction: int
    duty_pwm: int
    reason: str


def _slope(t: npt.NDArray[np.float64], x: npt.NDArray[np.float64]) -> float:
    return float(np.polyfit(t, x, 1)[0])


def steady_speed(
    t_s: npt.ArrayLike,
    position_mm: npt.ArrayLike,
    *,
    direction: int,
    duty_pwm: int,
    window_mm: tuple[float, float],
) -> StrokeSpeed:
    """The speed over the crossing of ``window_mm`` = (low, high) in ``direction`` (module doc).

    The crossing runs from the last sample before the entry edge (low for +1, high for -1) to the first
    sample beyond the exit edge; CalibrationError when the record never gets beyond the exit edge or has
    fewer than :data:`MIN_WINDOW_SAMPLES` samples in between.
    """
    if direction not in DIRECTION_NAMES:
        raise ValueError(f"direction must be +1 or -1, got {direction!r}")
    low, high = float(window_mm[0]), float(window_mm[1])
    if not low < high:
        raise ValueError(f"window_mm must be (low, high) with low < high, got {window_mm}")
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(position_mm, dtype=float)
    if t.size != x.size:
        raise ValueError(f"steady_speed needs arrays of one length, got {t.size} and {x.size}")
    entry, exit_ = (low, high) if direction > 0 else (high, low)
    name = DIRECTION_NAMES[direction]
    beyond = np.nonzero(direction * (x - exit_) >= 0.0)[0]
    if beyond.size == 0:
        reached = float(np.max(direction * x) * direction) if x.size else float("nan")
        raise CalibrationError(
            f"the {name} stroke at duty {duty_pwm} never crossed {exit_:g} mm (it got to {reached:.2f} mm)"
        )
    end = int(beyond[0])
    before = np.nonzero(direction * (x[:end] - entry) < 0.0)[0]
    start = int(before[-1]) + 1 if before.size else 0
    inside = slice(start, end)
    ti, xi = t[inside], x[inside]
    if ti.size < MIN_WINDOW_SAMPLES:
        raise CalibrationError(
            f"the {name} stroke at duty {duty_pwm} crossed {low:g}..{high:g} mm in {ti.size} samples; "
            f"a speed needs at least {MIN_WINDOW_SAMPLES} (a wider window, or telemetry every tick)"
        )
    coef = np.polyfit(ti, xi, 1)
    residual = float(np.sqrt(np.mean((np.polyval(coef, ti) - xi) ** 2)))
    half = ti.size // 2
    halves = (
        direction * _slope(ti[:half], xi[:half]) if half >= 3 else float("nan"),
        direction * _slope(ti[half:], xi[half:]) if ti.size - half >= 3 else float("nan"),
    )
    return StrokeSpeed(
        direction=direction,
        duty_pwm=int(duty_pwm),
        speed_mm_s=float(direction * coef[0]),
        samples=int(ti.size),
        residual_mm=residual,
        window_mm=(low, high),
        half_speeds_mm_s=halves,
    )


Stroke = StrokeSpeed | StrokeMissed


@dataclass(frozen=True)
class SpeedPoint:
    """Both strokes at one duty (magnitude): extending (+duty) and retracting (-duty)."""

    duty_pwm: int
    extend: Stroke
    retract: Stroke

    @property
    def mean_mm_s(self) -> float | None:
        """The mean of the two directions' speeds (the model has one gain for both), None if one missed."""
        if isinstance(self.extend, StrokeSpeed) and isinstance(self.retract, StrokeSpeed):
            return 0.5 * (self.extend.speed_mm_s + self.retract.speed_mm_s)
        return None


@dataclass(frozen=True)
class SpeedCurve:
    """The measured characteristic, by increasing duty, and the duties not measured because they lie in
    the dead zone (their speed is zero by the dead-zone measurement)."""

    points: tuple[SpeedPoint, ...]
    skipped_pwm: tuple[int, ...] = ()

    def __iter__(self) -> Iterator[SpeedPoint]:
        return iter(self.points)

    def measured(self) -> tuple[tuple[int, float], ...]:
        """(duty, mean speed) of every duty where both strokes gave a speed."""
        return tuple((p.duty_pwm, m) for p in self.points if (m := p.mean_mm_s) is not None)


def speed_duties(deadzone_pwm: int, duties: Sequence[int]) -> tuple[tuple[int, ...], tuple[int, ...]]:
    """(duties to measure, duties skipped) from the requested magnitudes: sorted, without repeats; those at
    or below the dead zone are skipped (the valve does not open there). ValueError outside 1..255."""
    wanted = sorted({int(d) for d in duties})
    bad = [d for d in wanted if not 1 <= d <= 255]
    if bad:
        raise ValueError(f"duties must be 1..255, got {bad}")
    return tuple(d for d in wanted if d > deadzone_pwm), tuple(d for d in wanted if d <= deadzone_pwm)


DEFAULT_DUTY_OFFSETS: tuple[int, ...] = (3, 6, 10, 15, 20, 30, 40, 60, 80, 100, 130, 160)
"""Default duties, as counts above the measured dead zone (plus full duty 255): dense near the dead zone,
where the speed of a meter-out cylinder rises fastest and the knee usually lies (docs/plant.md: 83-96 mm/s
extending at duty 45-50 on the default plant, against 110 mm/s for eq 6 at 180 counts)."""


def default_duties(deadzone_pwm: int) -> tuple[int, ...]:
    """:data:`DEFAULT_DUTY_OFFSETS` above ``deadzone_pwm``, and 255, within 1..255."""
    return tuple(sorted({min(255, deadzone_pwm + k) for k in DEFAULT_DUTY_OFFSETS} | {255}))
