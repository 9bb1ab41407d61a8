"""The pilot run's numerics: the full-speed extend and retract rates of a rod under a +-PWM square wave, from
its position telemetry, and the balanced duty they give (``identify --model position``).

A half period is a stretch of samples at one sign of the applied PWM. Its rate is the least-squares slope
v of position_mm = c + v t over the half period's steady part, the last ``steady_fraction`` of its samples
(the first part is the valve and chamber transient; end points would mix it in). The rates of the plant are
the medians over the half periods of each sign (one odd half period, e.g. the first stroke out of chambers at
their resting pressures, does not move them). A half period's displacement
is not v T: the rod needs a while to reverse and reach full speed. Extrapolated back, the steady line
passes the position the half period started from (the last sample of the one before) a lag tau after its
start, so the half period moves v (T - tau) (T beyond the transient). Zero drift over a period,
v_e (T_e - tau_e) = v_r (T_r - tau_r), gives

    T_r / T_e = tau_r / T_e + (v_e / v_r) (1 - tau_e / T_e),

the retract ratio at the excitation's mean extend time T_e. On the default plant v_e / v_r = 156 / 138 =
1.13 alone would be 21 % short: the reversal into retraction lags much longer (182 ms against 65 ms: the
cap chamber must bleed through its meter-out exhaust before the rod turns, docs/plant.md), and the ratio at
T_e = 0.35 s is 1.44. The retract rate is reached only some 0.3 s after the reversal there, so the pilot's
retractions must be about as long as the ones it balances (``IDENT_PILOT`` in
``bench.workflows.identification``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.identify.errors import ExcitationError


class PilotError(ExcitationError):
    """The pilot run cannot give a retract ratio (no motion, a stop reached, too few half periods): a
    device problem (exit 1), not a usage error."""


@dataclass(frozen=True)
class HalfPeriodRate:
    """One half period of the pilot: its PWM sign (+1 extend, -1 retract), its first sample, its length in
    samples and the slope over its steady part in mm/s."""

    sign: int
    start: int
    samples: int
    rate_mm_s: float
    lag_s: float
    """tau: the steady line reaches the previous half period's last position this long after the start
    (NaN for a half period with no sample before it)."""


@dataclass(frozen=True)
class PilotRates:
    """What the pilot measured: the full-speed extend rate v_e > 0 and retract rate v_r > 0 (mm/s) and the
    lags tau_e, tau_r (s), medians over the half periods of each sign; the zero-drift ratio T_r / T_e at the
    extend time T_e (``extend_time_s``), the ratio used (clamped to the sane range) and every half period."""

    extend_mm_s: float
    retract_mm_s: float
    extend_lag_s: float
    retract_lag_s: float
    extend_time_s: float
    measured_ratio: float
    retract_ratio: float
    clamped: bool
    halves: tuple[HalfPeriodRate, ...]

    def summary(self) -> dict[str, object]:
        """The JSON form written into model.json (``pilot``)."""
        return {
            "extend_mm_s": self.extend_mm_s,
            "retract_mm_s": self.retract_mm_s,
            "extend_lag_s": self.extend_lag_s,
            "retract_lag_s": self.retract_lag_s,
            "rate_ratio": self.extend_mm_s / self.retract_mm_s,
            "extend_time_s": self.extend_time_s,
            "measured_ratio": self.measured_ratio,
            "retract_ratio": self.retract_ratio,
            "clamped": self.clamped,
            "half_period_rates_mm_s": [h.rate_mm_s for h in self.halves],
        }


def _line(y: np.ndarray, t_s: np.ndarray) -> tuple[float, float]:
    """Least-squares (c, v) of y = c + v t (v in mm/s for y in mm and t in s)."""
    dt = t_s - t_s.mean()
    v = float(np.dot(dt, y - y.mean()) / np.dot(dt, dt))
    return float(y.mean() - v * t_s.mean()), v


def half_period_rates(
    position_mm: np.ndarray, pwm: np.ndarray, ts_s: float, *, steady_fraction: float, min_samples: int
) -> list[HalfPeriodRate]:
    """Every half period of ``pwm`` (a stretch of one nonzero sign; samples at 0 PWM belong to none) with
    the slope v of ``position_mm`` over its last ``steady_fraction`` of samples (at least ``min_samples`` of
    them, else the half period is left out) and its lag tau = (y_prev - c) / v - t_prev (t from the half
    period's first sample, t_prev = -Ts the sample before it, y_prev its position)."""
    position_mm = np.asarray(position_mm, dtype=float)
    pwm = np.asarray(pwm, dtype=float)
    if position_mm.shape != pwm.shape or position_mm.ndim != 1:
        raise PilotError(f"pilot record: position ({position_mm.shape}) and PWM ({pwm.shape}) differ")
    if not 0.0 < steady_fraction <= 1.0:
        raise ValueError(f"steady_fraction = {steady_fraction!r}: must be in (0, 1]")
    if min_samples < 2:
        raise ValueError(f"min_samples = {min_samples}: a slope needs at least 2 samples")
    if not np.all(np.isfinite(position_mm)):
        raise PilotError("pilot record: the position telemetry holds NaN or infinite values")
    sign = np.sign(pwm).astype(int)
    edges = np.flatnonzero(np.diff(sign) != 0) + 1
    out = []
    for start, stop in zip(np.r_[0, edges], np.r_[edges, sign.size], strict=True):
        if sign[start] == 0:
            continue
        steady = round(steady_fraction * (stop - start))
        if steady < min_samples:
            continue
        t_s = np.arange(stop - steady - start, stop - start) * ts_s
        c, rate = _line(position_mm[stop - steady : stop], t_s)
        lag = (position_mm[start - 1] - c) / rate + ts_s if start > 0 and rate != 0.0 else float("nan")
        out.append(HalfPeriodRate(int(sign[start]), int(start), int(stop - start), rate, float(lag)))
    return out


def pilot_rates(
    halves: list[HalfPeriodRate],
    *,
    extend_time_s: float,
    min_rate_mm_s: float,
    ratio_range: tuple[float, float],
    min_halves: int,
) -> PilotRates:
    """The extend and retract rates and lags (medians of each sign's half periods) and the zero-drift
    retract ratio at T_e = ``extend_time_s`` (module docstring), clamped to ``ratio_range``. Refused with
    :class:`PilotError`: fewer than ``min_halves`` half periods of a sign (with a lag), or a median rate
    below ``min_rate_mm_s`` or of the wrong direction (the rod did not move the way the PWM drives it)."""
    if extend_time_s <= 0.0:
        raise ValueError(f"extend_time_s = {extend_time_s!r}: must be positive")
    lo, hi = ratio_range
    if not 0.0 < lo <= hi:
        raise ValueError(f"ratio_range = {ratio_range!r}: need 0 < low <= high")
    rates, lags = {}, {}
    for sign, name in ((1, "extend"), (-1, "retract")):
        slopes = [h.rate_mm_s for h in halves if h.sign == sign]
        measured_lags = [h.lag_s for h in halves if h.sign == sign and np.isfinite(h.lag_s)]
        if len(slopes) < min_halves:
            raise PilotError(
                f"pilot run: {len(slopes)} {name} half period(s) long enough to measure, need {min_halves}"
            )
        rate = sign * float(np.median(slopes))
        if rate < min_rate_mm_s:
            raise PilotError(
                f"pilot run: the rod {name}s at {rate:.3g} mm/s at full duty (below {min_rate_mm_s:g} mm/s): "
                "no motion (air supply off, valves not driven, rod clamped or against a stop?)"
            )
        if len(measured_lags) < min_halves:
            raise PilotError(
                f"pilot run: {len(measured_lags)} {name} half period(s) after another one (for the reversal "
                f"lag), need {min_halves}"
            )
        rates[name], lags[name] = rate, float(np.median(measured_lags))
    t_r = lags["retract"] + rates["extend"] / rates["retract"] * (extend_time_s - lags["extend"])
    measured = t_r / extend_time_s
    ratio = min(max(measured, lo), hi)
    return PilotRates(
        rates["extend"],
        rates["retract"],
        lags["extend"],
        lags["retract"],
        extend_time_s,
        measured,
        ratio,
        ratio != measured,
        tuple(halves),
    )


def check_inside_stroke(position_mm: np.ndarray, limits_mm: tuple[float, float], margin_mm: float) -> None:
    """Refuse a pilot record whose rod came within ``margin_mm`` of the board's soft limits ``limits_mm``
    (SOFT_MIN, SOFT_MAX): beyond them the board trips SOFT_LIMIT and idles the valves, so a half period
    that gets that close was about to end on a fault or a stop, and bursts sized from it would get there."""
    position_mm = np.asarray(position_mm, dtype=float)
    lo, hi = limits_mm
    low, high = float(position_mm.min()), float(position_mm.max())
    if low < lo + margin_mm or high > hi - margin_mm:
        raise PilotError(
            f"pilot run: the rod reached {low:.1f}..{high:.1f} mm, within {margin_mm:g} mm of the soft "
            f"limits {lo:g}..{hi:g} mm: the bursts, whose extensions are longer, would reach them; check "
            "the soft limits (SOFT_MIN, SOFT_MAX) and the air supply, or pass --retract-ratio to skip "
            "the pilot"
        )
