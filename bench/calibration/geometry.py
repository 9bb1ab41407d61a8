"""Where on the stroke the procedure moves the rod, from the board's soft limits.

The soft limits (SOFT_MIN / SOFT_MAX) are the board's: a duty that drives the rod beyond one latches a
SOFT_LIMIT fault (docs/protocol.md), so the procedure never presses into an end stop, and everything it
does stays inside them with margins:

- guard: a duty that has driven the rod to within ``guard_margin_mm`` of a soft limit is stopped at once
  and the calibration ends with an error (nothing planned goes there);
- turn points, ``turn_margin_mm`` inside the limits, stand in for the end stops a speed stroke would
  start from. A stroke starts with a full-PWM run the other way into its turn point (so the chamber that
  exhausts during the stroke starts at supply pressure, as in continuous motion), and the turn point then
  holds the rod like an end stop until the stroke's duty moves it (:mod:`bench.workflows.calibration`);
- each direction's measuring window, ``window_mm`` wide, ``runout_mm`` before the far turn point: after
  the window the rod goes on at full PWM into that turn point, the next stroke's run-up (``runout_mm`` of
  it fills the chamber that exhausts next, as the prototype's press into an end stop did); the window
  starts at least ``min_runup_mm`` after the near turn point, so that the rod has reached its steady speed;
- the centre, where the dead-zone probes take place (the rod is moved back when it rests outside
  ``probe_region_mm``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bench.calibration.errors import GeometryError

GUARD_MARGIN_MM: float = 5.0
TURN_MARGIN_MM: float = 25.0
WINDOW_MM: float = 30.0
RUNOUT_MM: float = 45.0
MIN_RUNUP_MM: float = 60.0


@dataclass(frozen=True)
class StrokeGeometry:
    """Positions (mm) the procedure uses (module doc). ``turn_mm`` and ``guard_mm`` are (low, high);
    ``extend_window_mm`` and ``retract_window_mm`` are (low, high) whichever way the rod crosses them."""

    soft_limits_mm: tuple[float, float]
    guard_mm: tuple[float, float]
    turn_mm: tuple[float, float]
    extend_window_mm: tuple[float, float]
    retract_window_mm: tuple[float, float]
    centre_mm: float

    def window(self, direction: int) -> tuple[float, float]:
        """The measuring window of a stroke in ``direction`` (+1 extending, -1 retracting)."""
        return self.extend_window_mm if direction > 0 else self.retract_window_mm

    def turn(self, direction: int) -> float:
        """The turn point a stroke in ``direction`` starts from (low for +1, high for -1)."""
        return self.turn_mm[0] if direction > 0 else self.turn_mm[1]

    @property
    def probe_region_mm(self) -> tuple[float, float]:
        """Where a dead-zone probe may start: between the turn points."""
        return self.turn_mm

    def beyond_guard(self, position_mm: float, duty_pwm: int) -> bool:
        """Whether ``duty_pwm`` drives a rod at ``position_mm`` past a guard (towards its soft limit)."""
        low, high = self.guard_mm
        return (duty_pwm > 0 and position_mm >= high) or (duty_pwm < 0 and position_mm <= low)


def needed_stroke_mm(
    *,
    turn_margin_mm: float = TURN_MARGIN_MM,
    window_mm: float = WINDOW_MM,
    runout_mm: float = RUNOUT_MM,
    min_runup_mm: float = MIN_RUNUP_MM,
) -> float:
    """The soft-limit span the procedure needs."""
    return 2.0 * turn_margin_mm + min_runup_mm + window_mm + runout_mm


def stroke_geometry(
    soft_min_mm: float,
    soft_max_mm: float,
    *,
    guard_margin_mm: float = GUARD_MARGIN_MM,
    turn_margin_mm: float = TURN_MARGIN_MM,
    window_mm: float = WINDOW_MM,
    runout_mm: float = RUNOUT_MM,
    min_runup_mm: float = MIN_RUNUP_MM,
) -> StrokeGeometry:
    """The positions for soft limits ``soft_min_mm`` .. ``soft_max_mm``; GeometryError when they leave less
    than :func:`needed_stroke_mm` (checked before anything moves)."""
    if not (math.isfinite(soft_min_mm) and math.isfinite(soft_max_mm)):
        raise GeometryError(f"soft limits must be finite, got {soft_min_mm} .. {soft_max_mm} mm")
    if not 0.0 < guard_margin_mm < turn_margin_mm:
        raise ValueError(f"need 0 < guard margin < turn margin, got {guard_margin_mm}, {turn_margin_mm}")
    span = soft_max_mm - soft_min_mm
    needed = needed_stroke_mm(
        turn_margin_mm=turn_margin_mm, window_mm=window_mm, runout_mm=runout_mm, min_runup_mm=min_runup_mm
    )
    if span < needed:
        raise GeometryError(
            f"the soft limits SOFT_MIN {soft_min_mm:g} mm .. SOFT_MAX {soft_max_mm:g} mm leave {span:g} mm; "
            f"the speed strokes need {needed:g} mm ({turn_margin_mm:g} mm margins, a {min_runup_mm:g} mm "
            f"run-up, a {window_mm:g} mm window, a {runout_mm:g} mm run-out): widen them for the calibration"
        )
    low_turn, high_turn = soft_min_mm + turn_margin_mm, soft_max_mm - turn_margin_mm
    return StrokeGeometry(
        soft_limits_mm=(soft_min_mm, soft_max_mm),
        guard_mm=(soft_min_mm + guard_margin_mm, soft_max_mm - guard_margin_mm),
        turn_mm=(low_turn, high_turn),
        extend_window_mm=(high_turn - runout_mm - window_mm, high_turn - runout_mm),
        retract_window_mm=(low_turn + runout_mm, low_turn + runout_mm + window_mm),
        centre_mm=0.5 * (soft_min_mm + soft_max_mm),
    )
