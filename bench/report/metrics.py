"""Performance metrics of recorded responses: pure functions on arrays (no I/O, no device).

Conventions (stated in every report):

- A step is measured from the first sample whose setpoint shows the new value (t = 0 there), on the
  deviation from the value held before the step: :func:`step_info` (``control.step_info``'s
  definitions) is given ``y - y0`` with the reference step ``r - y0`` as the final value (not the
  measured final value), so a response that stops short of the reference is seen as such.
- Rise time: 10 % to 90 % of the reference step; settling time: the first time after which the response
  stays within 2 % of the reference step around the reference (``control.step_info`` defaults, the paper's
  T_R and T_S), the band never narrower than one sensor step (``settling_floor``: a 30 N force step's 2 %
  is 0.60 N, less than one 0.8437 N count of eq 40's ADC, and a loop that dithers between the two counts
  around its setpoint would never settle); overshoot in percent of the reference step.
- Percent steady-state error (the paper's %e_ss): ``100 |r - y_ss| / |r - y0|``, with ``y_ss`` the mean
  of the response over the last ``steady_window_s`` of the step's segment; for a step from zero this is
  the textbook ``100 |r - y_ss| / |r|``.
- RMS tracking error: ``sqrt(mean((r - y)^2))`` in the signal's own unit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from protocol.constants import FORCE_ADC_SLOPE_N, POSITION_COUNT_MM

RISE_LIMITS: tuple[float, float] = (0.1, 0.9)
"""Rise time from 10 % to 90 % of the reference step (the paper's T_R; ``control.step_info`` default)."""

SETTLING_BAND: float = 0.02
"""Settling time: within 2 % of the reference step (the paper's T_S; ``control.step_info`` default)."""

STEADY_WINDOW_S: float = 0.5
"""The steady-state value y_ss of a step is the mean response over this last part of its segment."""

SENSOR_STEP: dict[str, float] = {"position": POSITION_COUNT_MM, "force": FORCE_ADC_SLOPE_N}
"""One sensor step of each controlled quantity (mm, N): the narrowest settling band a reading can resolve
(the encoder's count; eq 40's ADC count)."""

SETPOINT_CHANGE_TOLERANCE: float = 1e-9
"""Two successive setpoint samples further apart than this (engineering unit) mark a step."""

MIN_SEGMENT_SAMPLES: int = 3
"""Fewest samples a segment (step, baseline window) must hold for a metric to mean anything."""

STATIC_FIT_START_S: float = 1.0
"""The static deflection under a mass is fitted from this long after the mass event on (the transient of
hanging it on is over by then); see ``bench.report.metrics.static_deflection``."""

TIME_TOLERANCE_S: float = 1e-9
"""Slack when a time on the sample grid is looked up (k * Ts is not exact in floating point)."""


class MetricError(ValueError):
    """The data cannot give the metric asked for (too short, no step, NaN); the message says which."""


@dataclass(frozen=True, slots=True)
class StepMetrics:
    """Step-response figures of one step (times in s from the step, errors in the signal's unit)."""

    t_step_s: float
    """Time of the step (first sample with the new setpoint) on the record's time axis."""
    initial: float
    """Value y0 held before the step (the setpoint before the step when no samples precede it)."""
    reference: float
    """The setpoint after the step, r."""
    steady_state: float
    """Mean of the response over the last ``steady_window_s`` of the segment, y_ss."""
    rise_s: float
    """10-90 % rise time of the reference step, NaN when the response never reaches 90 %."""
    settling_s: float
    """2 % settling time, NaN when the response has not settled by the end of the segment."""
    overshoot_pct: float
    """Peak beyond the reference, in percent of the reference step."""
    ess_pct: float
    """Percent steady-state error, 100 |r - y_ss| / |r - y0|."""
    rms_error: float
    """RMS of r - y over the segment, in the signal's unit."""
    steady_end_s: float = math.nan
    """When the steady-state window ends, s after the step (the end of the step's segment): y_ss is the mean
    over the ``steady_window_s`` before it."""
    settling_band: float = math.nan
    """Half-width of the settling band used, in the signal's unit: the larger of the band fraction of
    the step and the sensor step."""

    def as_dict(self) -> dict[str, float]:
        """Plain dict for JSON (NaN stays NaN; the JSON writer turns it into null)."""
        return asdict(self)


def _as_1d(name: str, values: ArrayLike) -> NDArray[np.float64]:
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 1:
        raise MetricError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise MetricError(f"{name} holds NaN or infinite values")
    return arr


def rms_error(output: ArrayLike, reference: ArrayLike) -> float:
    """RMS tracking error sqrt(mean((r - y)^2)) in the unit of the signals."""
    y = _as_1d("output", output)
    r = _as_1d("reference", reference)
    if y.shape != r.shape:
        raise MetricError(f"output and reference differ in length ({y.size} vs {r.size})")
    if y.size == 0:
        raise MetricError("no samples")
    return float(np.sqrt(np.mean((r - y) ** 2)))


def step_info(
    deviation: NDArray[np.float64],
    time_s: NDArray[np.float64],
    final: float,
    band: float,
    rise_limits: tuple[float, float],
) -> tuple[float, float, float]:
    """(rise time, settling time, overshoot %) of a response with final value ``final``.

    The definitions of ``control.step_info`` on time response data (python-control 0.10), written out so
    that the report does not import python-control and scipy.signal for three numbers: rise from the first
    sample at ``rise_limits[0]`` of ``final`` to the first at ``rise_limits[1]`` (both must exist);
    settling at the sample after the last one outside ``band`` (a fraction of ``final``), NaN when the last
    sample is outside; overshoot ``100 (max(sign(final) y) - |final|) / |final|``, 0 when that is negative.
    """
    sign = np.sign(final)
    lower = np.nonzero(sign * (deviation - rise_limits[0] * final) >= 0)[0][0]
    upper = np.nonzero(sign * (deviation - rise_limits[1] * final) >= 0)[0][0]
    rise = float(time_s[upper] - time_s[lower])
    outside = np.nonzero(np.abs(deviation / final - 1) >= band)[0]
    settled = 0 if outside.size == 0 else int(outside[-1]) + 1
    settling = float(time_s[settled]) if settled < time_s.size else math.nan
    beyond = float((sign * deviation).max()) - abs(final)
    overshoot = abs(100.0 * beyond / final) if beyond > 0 else 0.0
    return rise, settling, overshoot


def step_metrics(
    time_s: ArrayLike,
    output: ArrayLike,
    *,
    t_step_s: float,
    initial: float,
    reference: float,
    t_end_s: float | None = None,
    steady_window_s: float = STEADY_WINDOW_S,
    settling_band: float = SETTLING_BAND,
    rise_limits: tuple[float, float] = RISE_LIMITS,
    settling_floor: float = 0.0,
) -> StepMetrics:
    """Rise, settling, overshoot, %e_ss and RMS error of one step from ``initial`` to ``reference``.

    Uses the samples with ``t_step_s <= t < t_end_s`` (to the end when ``t_end_s`` is None). The response
    handed to :func:`step_info` is ``y - initial`` on ``t - t_step_s`` with ``final_output =
    reference - initial`` (see the module docstring for the conventions). The settling band is
    ``settling_band`` of the step, widened to ``settling_floor`` (the signal's unit) where that is more.
    """
    t = _as_1d("time_s", time_s)
    y = _as_1d("output", output)
    if t.shape != y.shape:
        raise MetricError(f"time_s and output differ in length ({t.size} vs {y.size})")
    step = reference - initial
    if not math.isfinite(step) or step == 0.0:
        raise MetricError(f"no step: initial {initial!r} equals reference {reference!r}")
    end = math.inf if t_end_s is None else t_end_s
    sel = (t >= t_step_s) & (t < end)
    ts = t[sel] - t_step_s
    ys = y[sel]
    if ts.size < MIN_SEGMENT_SAMPLES:
        raise MetricError(f"only {ts.size} samples in the step's segment starting at {t_step_s} s")
    if ts[-1] < steady_window_s:
        raise MetricError(
            f"segment of {ts[-1]:.3f} s is shorter than the steady-state window of {steady_window_s} s"
        )
    dev = ys - initial
    band = max(settling_band, settling_floor / abs(step))
    lo, hi = rise_limits
    # step_info indexes the first crossing of each rise limit and fails when there is none
    if np.any(np.sign(step) * (dev - hi * step) >= 0.0):
        rise, settling, overshoot = step_info(dev, ts, step, band, (lo, hi))
    else:
        rise = math.nan
        settling = math.nan
        overshoot = 0.0
    y_ss = float(np.mean(ys[ts >= ts[-1] - steady_window_s]))
    ess = 100.0 * abs(reference - y_ss) / abs(step)
    return StepMetrics(
        t_step_s=float(t_step_s),
        initial=float(initial),
        reference=float(reference),
        steady_state=y_ss,
        rise_s=rise,
        settling_s=settling,
        overshoot_pct=overshoot,
        ess_pct=ess,
        rms_error=rms_error(ys, np.full_like(ys, reference)),
        steady_end_s=float(ts[-1]),
        settling_band=band * abs(step),
    )


def setpoint_changes(setpoint: ArrayLike, tolerance: float = SETPOINT_CHANGE_TOLERANCE) -> NDArray[np.intp]:
    """Indices i where ``setpoint[i]`` differs from ``setpoint[i - 1]`` by more than ``tolerance``."""
    r = _as_1d("setpoint", setpoint)
    return np.nonzero(np.abs(np.diff(r)) > tolerance)[0] + 1


def multistep_metrics(
    time_s: ArrayLike,
    output: ArrayLike,
    setpoint: ArrayLike,
    *,
    steady_window_s: float = STEADY_WINDOW_S,
    tolerance: float = SETPOINT_CHANGE_TOLERANCE,
    settling_floor: float = 0.0,
) -> list[StepMetrics]:
    """:func:`step_metrics` of every setpoint change in a record, each up to the next change.

    The initial value of each step is the mean output over the last ``steady_window_s`` before it (what
    the loop actually held), or the previous setpoint when fewer than ``MIN_SEGMENT_SAMPLES`` samples
    precede it.
    """
    t = _as_1d("time_s", time_s)
    y = _as_1d("output", output)
    r = _as_1d("setpoint", setpoint)
    if not t.shape == y.shape == r.shape:
        raise MetricError(f"time_s, output and setpoint differ in length ({t.size}, {y.size}, {r.size})")
    idx = setpoint_changes(r, tolerance)
    if idx.size == 0:
        raise MetricError("the setpoint never changes: no step to measure")
    bounds = [*idx.tolist(), t.size]
    result: list[StepMetrics] = []
    for k, i in enumerate(idx.tolist()):
        start = 0 if k == 0 else bounds[k - 1]
        held = y[start:i][t[start:i] >= t[i] - steady_window_s]
        y0 = float(np.mean(held)) if held.size >= MIN_SEGMENT_SAMPLES else float(r[i - 1])
        t_end = float(t[bounds[k + 1]]) if bounds[k + 1] < t.size else None
        result.append(
            step_metrics(
                t,
                y,
                t_step_s=float(t[i]),
                initial=y0,
                reference=float(r[i]),
                t_end_s=t_end,
                steady_window_s=steady_window_s,
                settling_floor=settling_floor,
            )
        )
    return result


@dataclass(frozen=True, slots=True)
class DeflectionMetrics:
    """How far a payload pushes a compliant rod from where it was held (mm, s from the event)."""

    t_event_s: float
    """Time the payload was applied, on the record's time axis."""
    baseline_mm: float
    """Mean position over the window before the event."""
    peak_mm: float
    """Largest |position - baseline| between the event and the end of the window (the peak deflection)."""
    peak_time_s: float
    """When the peak happened, s after the event."""
    at_delay_mm: dict[float, float]
    """|position - baseline| at fixed delays after the event (s -> mm), NaN past the window."""
    static_mm: float = math.nan
    """A fitted extra, not a reading: the spring's static deflection with the integrator's decay taken out
    (see :func:`static_deflection`); NaN when no decay time constant was given."""
    static_residual_mm: float = math.nan
    """RMS residual of that fit (mm)."""

    def as_dict(self) -> dict[str, object]:
        """Plain dict for JSON (delays become string keys such as ``"0.5"``)."""
        return {
            "t_event_s": self.t_event_s,
            "baseline_mm": self.baseline_mm,
            "peak_mm": self.peak_mm,
            "peak_time_s": self.peak_time_s,
            "at_delay_mm": {f"{d:g}": v for d, v in self.at_delay_mm.items()},
            "static_mm": self.static_mm,
            "static_residual_mm": self.static_residual_mm,
        }


def deflection_metrics(
    time_s: ArrayLike,
    position_mm: ArrayLike,
    *,
    t_event_s: float,
    t_end_s: float,
    delays_s: tuple[float, ...],
    baseline_window_s: float = STEADY_WINDOW_S,
    decay_tau_s: float | None = None,
    fit_start_s: float = STATIC_FIT_START_S,
) -> DeflectionMetrics:
    """Deflection after a mass event: delta(t) = |x(t) - x_base|, its peak and its values at fixed delays.

    ``x_base`` is the mean position over ``baseline_window_s`` before ``t_event_s``; the peak is taken over
    ``t_event_s <= t < t_end_s`` (e.g. until the mass is removed). Theory for an ideal spring of stiffness
    ks is delta = m g / ks (eq 27); with the compliance integrator (eq 42) the static deflection then decays
    with time constant ks / kI, which is why both the peak and fixed-delay values are reported. Given
    ``decay_tau_s`` = ks / kI, :func:`static_deflection` also estimates the spring's own deflection.
    """
    t = _as_1d("time_s", time_s)
    x = _as_1d("position_mm", position_mm)
    if t.shape != x.shape:
        raise MetricError(f"time_s and position_mm differ in length ({t.size} vs {x.size})")
    if not t_end_s > t_event_s:
        raise MetricError(f"t_end_s {t_end_s} must be after t_event_s {t_event_s}")
    base_sel = (t < t_event_s) & (t >= t_event_s - baseline_window_s)
    if np.count_nonzero(base_sel) < MIN_SEGMENT_SAMPLES:
        raise MetricError(
            f"fewer than {MIN_SEGMENT_SAMPLES} samples in the {baseline_window_s} s "
            f"before the event at {t_event_s} s"
        )
    baseline = float(np.mean(x[base_sel]))
    win = (t >= t_event_s) & (t < t_end_s)
    if np.count_nonzero(win) < MIN_SEGMENT_SAMPLES:
        raise MetricError(f"fewer than {MIN_SEGMENT_SAMPLES} samples between {t_event_s} s and {t_end_s} s")
    tw = t[win] - t_event_s
    dw = np.abs(x[win] - baseline)
    k = int(np.argmax(dw))
    at: dict[float, float] = {}
    for d in delays_s:
        if d < 0.0:
            raise MetricError(f"delay {d} s is negative")
        j = int(np.searchsorted(tw, d - TIME_TOLERANCE_S))
        at[float(d)] = float(dw[j]) if j < tw.size else math.nan
    fit = None
    if decay_tau_s is not None:
        try:
            fit = static_fit(tw, dw, decay_tau_s, fit_start_s)
        except MetricError:  # too short a record to fit: the extra is missing, the readings stand
            fit = None
    return DeflectionMetrics(
        t_event_s=float(t_event_s),
        baseline_mm=baseline,
        peak_mm=float(dw[k]),
        peak_time_s=float(tw[k]),
        at_delay_mm=at,
        static_mm=math.nan if fit is None else fit.static_mm,
        static_residual_mm=math.nan if fit is None else fit.residual_rms_mm,
    )


@dataclass(frozen=True)
class StaticFit:
    """The fitted static deflection and how well the decay model describes the samples it was fitted on."""

    static_mm: float
    """delta_0 of delta(t) = delta_0 exp(-t / tau)."""
    residual_rms_mm: float
    """RMS of the samples' deviation from the fitted decay (mm): large when the record is no such decay."""


def static_fit(
    since_event_s: ArrayLike, deflection_mm: ArrayLike, decay_tau_s: float, fit_start_s: float
) -> StaticFit:
    """:func:`static_deflection` and the RMS residual of the fit (a fitted reading is only as good as it)."""
    t = _as_1d("since_event_s", since_event_s)
    d = _as_1d("deflection_mm", deflection_mm)
    delta0 = static_deflection(t, d, decay_tau_s, fit_start_s)
    sel = t >= fit_start_s
    residual = d[sel] - delta0 * np.exp(-t[sel] / decay_tau_s)
    return StaticFit(delta0, float(np.sqrt(np.mean(residual**2))))


def static_deflection(
    since_event_s: ArrayLike, deflection_mm: ArrayLike, decay_tau_s: float, fit_start_s: float
) -> float:
    """The static deflection delta_0 of the spring alone, from a record that the integrator makes decay.

    Quasi-static under a constant load m g, eq (41)-(42) give ks delta + I = m g and dI/dt = kI delta, so
    delta(t) = delta_0 exp(-t / tau) with tau = ks / kI and delta_0 = m g / ks (eq 27). delta_0 is the
    least-squares amplitude of that known decay over the samples with ``t >= fit_start_s`` (after the
    transient of the mass being hung on): delta_0 = sum(delta_i w_i) / sum(w_i^2), w_i = exp(-t_i / tau).
    """
    t = _as_1d("since_event_s", since_event_s)
    d = _as_1d("deflection_mm", deflection_mm)
    if not decay_tau_s > 0.0:
        raise MetricError(f"decay time constant must be > 0 s, got {decay_tau_s!r}")
    sel = t >= fit_start_s
    if np.count_nonzero(sel) < MIN_SEGMENT_SAMPLES:
        raise MetricError(f"fewer than {MIN_SEGMENT_SAMPLES} samples after {fit_start_s} s to fit the decay")
    w = np.exp(-t[sel] / decay_tau_s)
    return float(np.dot(d[sel], w) / np.dot(w, w))
