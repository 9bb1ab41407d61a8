"""The valves' dead zone from probes: open-loop duties held on a free rod at rest, vented chambers.

A PWM pulse shorter than a valve's opening delay never opens it, so a duty p opens valve 1 (p > 0) or 2
(p < 0) only above the dead zone dz (emulator/firmware/actuation.py; on the default plant 255 t_on / T_pwm
= 40.8 counts, docs/plant.md). A probe holds one duty for at most :data:`PROBE_HOLD_S` from rest
(:mod:`bench.calibration.rest`) and has *opened* the valve when the force reading (the chamber pressure,
eq 40) or the encoder moves in the probe's direction by more than its threshold: the pulsed chamber
fills and pushes the rod. The moving mean over :data:`SMOOTHING_SAMPLES` samples keeps a single noisy
reading from counting.

The dead zone of one direction is the largest duty that left the valve closed (the firmware's PWM_DEADZONE
convention: dz + 1 is the first duty that opens). :class:`DeadZoneSearch` chooses the duties: upwards by
doubling until one opens, then bisection to one count, then both duties of the boundary once more.
:func:`deadzone_from_probes` reads the result off every probe taken, tolerating a boundary that noise
makes flicker by a count or two and refusing probes that contradict each other more than that.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bench.calibration.errors import CalibrationError
from protocol.constants import FORCE_ADC_SLOPE_N, PWM_MAX

PROBE_HOLD_S: float = 0.5
"""Longest a probe holds its duty (a probe that opens the valve ends as soon as that is seen)."""

OPENING_FORCE_N: float = 1.5 * FORCE_ADC_SLOPE_N
"""Force change (in the probe's direction) that shows an opened valve: more than one ADC count (a reading
at rest may sit on the edge of a count and flicker by one), i.e. two counts of 0.8437 N (eq 40)."""

OPENING_MOTION_MM: float = 0.1
"""Rod motion (in the probe's direction) that shows an opened valve: 10 encoder counts."""

SMOOTHING_SAMPLES: int = 5
"""Samples of the moving mean the thresholds are applied to (50 ms at Ts = 0.01 s)."""

SUSTAINED_FORCE_N: float = 0.6 * FORCE_ADC_SLOPE_N
"""A smaller force change that shows an opened valve when it lasts: the mean of the probe's last
:data:`SUSTAINED_SAMPLES` samples this far above the rest mean. A valve that barely opens fills its chamber
during the pulse and the 3/2 valve exhausts it for the rest of the period, so the pressure can settle less
than two ADC counts above rest; flicker of the reading at rest averages out of both means."""

SUSTAINED_SAMPLES: int = 20
"""Samples (200 ms) the sustained change is averaged over."""

SEARCH_START_PWM: int = 16
"""First duty the search probes; it doubles from there until a duty opens the valve."""

MAX_DISAGREEMENT_PWM: int = 3
"""Widest span of duties over which probes may contradict each other (a boundary flickering with noise);
wider contradictions are refused (:func:`deadzone_from_probes`)."""

DIRECTION_NAMES: dict[int, str] = {1: "extending", -1: "retracting"}


def _direction(direction: int) -> int:
    if direction not in DIRECTION_NAMES:
        raise ValueError(f"direction must be +1 (extending) or -1 (retracting), got {direction!r}")
    return direction


@dataclass(frozen=True)
class ProbeResult:
    """One probe: its direction (+1 valve 1, extending; -1 valve 2, retracting), the duty held (magnitude),
    the largest moving-mean change of force and position in that direction, how long it was held, and
    whether it opened the valve."""

    direction: int
    duty_pwm: int
    opened: bool
    force_change_n: float
    motion_mm: float
    held_s: float


def _moving_mean(values: npt.NDArray[np.float64], n: int) -> npt.NDArray[np.float64]:
    if values.size < n:
        return np.array([float(np.mean(values))]) if values.size else values
    return np.convolve(values, np.full(n, 1.0 / n), mode="valid")


def probe_result(
    direction: int,
    duty_pwm: int,
    t_s: npt.ArrayLike,
    position_mm: npt.ArrayLike,
    force_n: npt.ArrayLike,
    *,
    rest_force_n: float,
    rest_position_mm: float,
    force_threshold_n: float = OPENING_FORCE_N,
    motion_threshold_mm: float = OPENING_MOTION_MM,
    smoothing: int = SMOOTHING_SAMPLES,
) -> ProbeResult:
    """Whether a probe opened the valve (module doc), from the samples taken while its duty was held and
    the rest state before it."""
    sign = _direction(direction)
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(position_mm, dtype=float)
    f = np.asarray(force_n, dtype=float)
    if not t.size == x.size == f.size:
        raise ValueError(f"probe_result needs arrays of one length, got {t.size}, {x.size}, {f.size}")
    if t.size == 0:
        raise CalibrationError(f"the probe at duty {sign * duty_pwm} has no samples (telemetry lost?)")
    force_change = float(np.max(sign * (_moving_mean(f, smoothing) - rest_force_n)))
    motion = float(np.max(sign * (_moving_mean(x, smoothing) - rest_position_mm)))
    sustained = (
        float(sign * (np.mean(f[-SUSTAINED_SAMPLES:]) - rest_force_n)) if f.size >= SUSTAINED_SAMPLES else 0.0
    )
    return ProbeResult(
        direction=sign,
        duty_pwm=int(duty_pwm),
        opened=force_change >= force_threshold_n
        or sustained >= SUSTAINED_FORCE_N
        or motion >= motion_threshold_mm,
        force_change_n=force_change,
        motion_mm=motion,
        held_s=float(t[-1] - t[0]) if t.size > 1 else 0.0,
    )


@dataclass(frozen=True)
class DeadZone:
    """One direction's dead zone: the largest duty that left the valve closed (``deadzone_pwm``), the
    smallest that opened it, every probe taken, and how many probes contradict that boundary (noise)."""

    direction: int
    deadzone_pwm: int
    first_open_pwm: int
    probes: tuple[ProbeResult, ...]
    contradicting: int = 0

    @property
    def name(self) -> str:
        return DIRECTION_NAMES[self.direction]


def deadzone_from_probes(direction: int, probes: Sequence[ProbeResult]) -> DeadZone:
    """The dead zone of one direction from its probes (see the module doc).

    The boundary is the duty theta that the fewest probes contradict (closed above theta, opened at or below
    it; duty 0 never opens), the largest such theta on a tie. CalibrationError when no probe opened the
    valve, or when the contradicting probes span more than :data:`MAX_DISAGREEMENT_PWM` counts.
    """
    sign = _direction(direction)
    mine = tuple(p for p in probes if p.direction == sign)
    name = DIRECTION_NAMES[sign]
    opened = sorted(p.duty_pwm for p in mine if p.opened)
    closed = sorted(p.duty_pwm for p in mine if not p.opened)
    if not opened:
        highest = max(closed, default=0)
        raise CalibrationError(
            f"no probe opened the valve {name}: duties up to {highest} left the force reading and the "
            "encoder at rest. Is the supply pressure on, the valve wired, the rod free?"
        )
    candidates = sorted({0, *closed})
    best = max(
        candidates,
        key=lambda theta: (-(sum(d > theta for d in closed) + sum(d <= theta for d in opened)), theta),
    )
    wrong = [d for d in closed if d > best] + [d for d in opened if d <= best]
    if wrong and max(*wrong, best) - min(*wrong, best) > MAX_DISAGREEMENT_PWM:
        raise CalibrationError(
            f"the {name} probes contradict each other: duty {best} is the best boundary, but duties "
            f"{sorted(wrong)} say otherwise (more than {MAX_DISAGREEMENT_PWM} counts apart). Is the force "
            "reading or the encoder very noisy, or the supply pressure changing?"
        )
    first_open = min(d for d in opened if d > best) if any(d > best for d in opened) else best + 1
    return DeadZone(sign, int(best), int(first_open), mine, len(wrong))


class DeadZoneSearch:
    """Chooses the next duty to probe in one direction (module doc): doubling from ``start_pwm`` until a
    duty opens the valve, bisection down to one count, then both duties of the boundary probed once more.
    Feed each result to :meth:`record`; :meth:`next_duty` is None when the search is done."""

    def __init__(self, start_pwm: int = SEARCH_START_PWM, *, confirm: bool = True) -> None:
        if not 1 <= start_pwm <= PWM_MAX:
            raise ValueError(f"start_pwm must be 1..{PWM_MAX}, got {start_pwm}")
        self._start = start_pwm
        self._confirm = confirm
        self.closed_max = 0
        self.open_min: int | None = None
        self._counts: dict[int, int] = {}
        self._confirming = False

    def record(self, duty_pwm: int, opened: bool) -> None:
        self._counts[duty_pwm] = self._counts.get(duty_pwm, 0) + 1
        if self._confirming:
            return
        if opened:
            self.open_min = duty_pwm if self.open_min is None else min(self.open_min, duty_pwm)
        else:
            self.closed_max = max(self.closed_max, duty_pwm)

    def next_duty(self) -> int | None:
        if self.open_min is None:
            if self.closed_max >= PWM_MAX:
                return None  # nothing opens: deadzone_from_probes says so
            return self._start if self.closed_max == 0 else min(PWM_MAX, 2 * self.closed_max)
        if self.open_min - self.closed_max > 1:
            return (self.closed_max + self.open_min) // 2
        if not self._confirm:
            return None
        self._confirming = True
        for duty in (self.closed_max, self.open_min):
            if duty > 0 and self._counts.get(duty, 0) < 2:
                return duty
        return None
