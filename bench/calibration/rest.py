"""When a free rod with vented chambers is "at rest": the known state every dead-zone probe starts from.

With 3/2 valves at PWM 0 both chambers exhaust (docs/plant.md, The physical plant), so after a probe the
force reading decays towards its vented value and the rod stops. The state is reached when neither moves:
the means of the last two windows of ``window_s`` differ by less than the tolerances. The force tolerance is
a fraction of one ADC count (eq 40, 0.8437 N per count, docs/paper.md "Force sensor") so that what is still
left of a decay cannot add up to an opening step during the next probe; the mean over a window, rather than
single samples, keeps sensor noise from deciding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from protocol.constants import FORCE_ADC_SLOPE_N

REST_WINDOW_S: float = 0.3
"""Length of each of the two windows whose means are compared."""

REST_FORCE_TOLERANCE_N: float = 0.2 * FORCE_ADC_SLOPE_N
"""Largest change of the mean force between the two windows at rest (0.3 ADC count, 0.25 N): a vented
chamber that still decays at this rate moves the reading by less than half a count during a 0.5 s probe."""

REST_POSITION_TOLERANCE_MM: float = 0.02
"""Largest change of the mean encoder position between the two windows at rest (2 encoder counts)."""


@dataclass(frozen=True)
class RestState:
    """The last window's mean force and position, how much they moved since the window before, and whether
    that is rest (both within their tolerances)."""

    force_n: float
    position_mm: float
    force_drift_n: float
    position_drift_mm: float
    settled: bool


def rest_state(
    t_s: npt.ArrayLike,
    position_mm: npt.ArrayLike,
    force_n: npt.ArrayLike,
    *,
    window_s: float = REST_WINDOW_S,
    force_tolerance_n: float = REST_FORCE_TOLERANCE_N,
    position_tolerance_mm: float = REST_POSITION_TOLERANCE_MM,
) -> RestState:
    """Compare the last ``window_s`` of the record with the ``window_s`` before it (see the module doc).

    A record shorter than two windows (a window with less than half the other's samples, or fewer than two
    samples in the last one: lost samples, or not waited long enough) is not settled yet.
    """
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(position_mm, dtype=float)
    f = np.asarray(force_n, dtype=float)
    if not t.size == x.size == f.size:
        raise ValueError(f"rest_state needs arrays of one length, got {t.size}, {x.size}, {f.size}")
    if t.size == 0:
        return RestState(float("nan"), float("nan"), float("inf"), float("inf"), False)
    end = float(t[-1])
    last = t > end - window_s
    before = (t > end - 2.0 * window_s) & ~last
    if np.count_nonzero(last) < 2 or np.count_nonzero(before) < 0.5 * np.count_nonzero(last):
        return RestState(float(np.mean(f[last])), float(np.mean(x[last])), float("inf"), float("inf"), False)
    force_drift = abs(float(np.mean(f[last]) - np.mean(f[before])))
    position_drift = abs(float(np.mean(x[last]) - np.mean(x[before])))
    return RestState(
        force_n=float(np.mean(f[last])),
        position_mm=float(np.mean(x[last])),
        force_drift_n=force_drift,
        position_drift_mm=position_drift,
        settled=force_drift <= force_tolerance_n and position_drift <= position_tolerance_mm,
    )
