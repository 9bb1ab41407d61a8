"""The metric functions on signals whose figures are known in closed form (first and second order)."""

from __future__ import annotations

import math

import control
import numpy as np
import pytest

from bench.report.metrics import (
    SENSOR_STEP,
    SETTLING_BAND,
    STEADY_WINDOW_S,
    MetricError,
    deflection_metrics,
    multistep_metrics,
    rms_error,
    static_deflection,
    step_metrics,
)
from bench.report.reference import quantize_force_n
from protocol.constants import FORCE_ADC_SLOPE_N

DT = 0.001


def first_order(t: np.ndarray, tau: float) -> np.ndarray:
    return 1.0 - np.exp(-t / tau)


def second_order(t: np.ndarray, zeta: float, wn: float) -> np.ndarray:
    wd = wn * math.sqrt(1.0 - zeta**2)
    phi = math.acos(zeta)
    return 1.0 - np.exp(-zeta * wn * t) * np.sin(wd * t + phi) / math.sqrt(1.0 - zeta**2)


@pytest.mark.parametrize("tau", [0.05, 0.2, 0.7])
def test_first_order_rise_and_settling_match_the_closed_form(tau: float) -> None:
    t = np.arange(0.0, 12 * tau, DT)
    m = step_metrics(t, first_order(t, tau), t_step_s=0.0, initial=0.0, reference=1.0)
    assert m.rise_s == pytest.approx(tau * math.log(9.0), abs=2 * DT)  # 10 % -> 90 %
    assert m.settling_s == pytest.approx(tau * math.log(50.0), abs=2 * DT)  # within 2 %
    assert m.overshoot_pct == 0.0
    # y_ss is the mean over the last STEADY_WINDOW_S: 1 - tau/w (e^-(T-w)/tau - e^-T/tau)
    end, w = t[-1], STEADY_WINDOW_S
    expected_ess = 100 * tau / w * (math.exp(-(end - w) / tau) - math.exp(-end / tau))
    assert m.ess_pct == pytest.approx(expected_ess, rel=0.02)


@pytest.mark.parametrize("zeta", [0.3, 0.5, 0.7])
def test_second_order_overshoot_matches_the_closed_form(zeta: float) -> None:
    wn = 10.0
    t = np.arange(0.0, 10.0, DT)
    m = step_metrics(t, second_order(t, zeta, wn), t_step_s=0.0, initial=0.0, reference=1.0)
    expected = 100.0 * math.exp(-math.pi * zeta / math.sqrt(1.0 - zeta**2))
    assert m.overshoot_pct == pytest.approx(expected, rel=1e-3)
    # the settling time lies within the classic envelope bound -ln(0.02 sqrt(1 - zeta^2)) / (zeta wn)
    assert m.settling_s <= -math.log(0.02 * math.sqrt(1 - zeta**2)) / (zeta * wn) + DT


def test_metrics_agree_with_control_on_a_discrete_system() -> None:
    """A discrete second-order system: our function on its sampled step equals control's own analysis."""
    sys = control.tf([0.02, 0.015], [1.0, -1.6, 0.66], 0.01)
    resp = control.step_response(sys, T=np.arange(0.0, 4.0, 0.01))
    y = np.asarray(resp.outputs).ravel()
    info = control.step_info(sys, T=np.arange(0.0, 4.0, 0.01))
    dc = float(control.dcgain(sys))
    m = step_metrics(resp.time, y, t_step_s=0.0, initial=0.0, reference=dc)
    assert m.rise_s == pytest.approx(info["RiseTime"])
    assert m.settling_s == pytest.approx(info["SettlingTime"])
    assert m.overshoot_pct == pytest.approx(info["Overshoot"])


def test_the_step_is_measured_on_the_deviation_from_where_it_starts_in_either_direction() -> None:
    tau = 0.2
    t = np.arange(-1.0, 3.0, DT)
    base = first_order(np.clip(t, 0.0, None), tau)
    up = step_metrics(t, base, t_step_s=0.0, initial=0.0, reference=1.0)
    shifted = step_metrics(t + 5.0, 50.0 + 100.0 * base, t_step_s=5.0, initial=50.0, reference=150.0)
    down = step_metrics(t, 150.0 - 100.0 * base, t_step_s=0.0, initial=150.0, reference=50.0)
    for m in (shifted, down):
        assert m.rise_s == pytest.approx(up.rise_s, abs=DT)
        assert m.settling_s == pytest.approx(up.settling_s, abs=DT)
    assert up.t_step_s == 0.0 and shifted.t_step_s == 5.0


def test_the_reference_is_the_final_value_so_an_offset_shows_as_error() -> None:
    """A response settling 5 % short of the reference: %e_ss is 5 and it never settles within 2 %."""
    t = np.arange(0.0, 5.0, DT)
    y = 0.95 * first_order(t, 0.2)
    m = step_metrics(t, y, t_step_s=0.0, initial=0.0, reference=1.0)
    assert m.ess_pct == pytest.approx(5.0, abs=0.01)
    assert math.isnan(m.settling_s)
    assert m.steady_state == pytest.approx(0.95, abs=1e-4)


def test_a_response_that_never_reaches_90_percent_has_no_rise_time() -> None:
    t = np.arange(0.0, 3.0, DT)
    m = step_metrics(t, 0.5 * first_order(t, 0.1), t_step_s=0.0, initial=0.0, reference=1.0)
    assert math.isnan(m.rise_s) and math.isnan(m.settling_s)
    assert m.ess_pct == pytest.approx(50.0, abs=0.01)


def test_rms_error_of_a_constant_offset_is_the_offset() -> None:
    assert rms_error([1.0, 2.0, 3.0], [1.5, 2.5, 3.5]) == pytest.approx(0.5)
    assert rms_error([0.0, 0.0], [3.0, -4.0]) == pytest.approx(math.sqrt(12.5))


def test_multistep_finds_every_setpoint_change_and_measures_each_step() -> None:
    tau = 0.1
    t = np.arange(0.0, 6.0, 0.01)
    levels = [(0.0, 0.0), (1.0, 10.0), (3.0, 30.0), (4.5, 20.0)]
    r = np.zeros_like(t)
    y = np.zeros_like(t)
    prev = 0.0
    for (t0, level), nxt in zip(levels, [*levels[1:], (math.inf, 0.0)], strict=True):
        seg = (t >= t0) & (t < nxt[0])
        r[seg] = level
        y[seg] = prev + (level - prev) * first_order(t[seg] - t0, tau)
        prev = float(y[seg][-1])
    steps = multistep_metrics(t, y, r)
    assert [s.t_step_s for s in steps] == pytest.approx([1.0, 3.0, 4.5])
    assert [s.reference for s in steps] == [10.0, 30.0, 20.0]
    for s in steps:
        assert s.rise_s == pytest.approx(tau * math.log(9.0), abs=0.011)
        assert s.ess_pct < 0.1


def test_deflection_peak_and_fixed_delays_of_a_decaying_sag() -> None:
    """x = 100 - 30 exp(-(t - 2)/5) after a mass at t = 2 s: peak 30 mm, 30 e^-0.2 at 1 s."""
    t = np.arange(0.0, 10.0, 0.01)
    x = np.where(t < 2.0, 100.0, 100.0 - 30.0 * np.exp(-(t - 2.0) / 5.0))
    d = deflection_metrics(t, x, t_event_s=2.0, t_end_s=8.0, delays_s=(0.0, 1.0, 20.0))
    assert d.baseline_mm == pytest.approx(100.0)
    assert d.peak_mm == pytest.approx(30.0)
    assert d.peak_time_s == pytest.approx(0.0, abs=1e-9)
    assert d.at_delay_mm[1.0] == pytest.approx(30.0 * math.exp(-0.2), rel=1e-6)
    assert math.isnan(d.at_delay_mm[20.0])


def test_static_deflection_takes_the_integrators_decay_out() -> None:
    """Quasi-static compliance under a load: delta = delta_0 exp(-t kI / ks) (eq 41-42); the fit returns
    delta_0 = m g / ks whatever transient precedes the fit window."""
    ks, ki = 0.5, 0.1
    tau = ks / ki
    delta0 = 3.0 * 9.81 / ks
    t = np.arange(0.0, 8.0, 0.01)
    d = delta0 * np.exp(-t / tau)
    d[t < 0.6] *= 1.0 + 0.5 * np.sin(40 * t[t < 0.6])  # an overshooting transient, before the fit window
    assert static_deflection(t, d, tau, fit_start_s=1.0) == pytest.approx(delta0, rel=1e-12)
    x = np.concatenate([np.full(200, 100.0), 100.0 + d])
    tt = np.arange(x.size) * 0.01
    m = deflection_metrics(tt, x, t_event_s=2.0, t_end_s=10.0, delays_s=(1.0,), decay_tau_s=tau)
    assert m.static_mm == pytest.approx(delta0, rel=1e-9)
    assert m.peak_mm > delta0 * 1.2  # the transient's overshoot is what the peak reads


def test_metric_errors_name_what_is_wrong() -> None:
    t = np.arange(0.0, 1.0, 0.01)
    with pytest.raises(MetricError, match="no step"):
        step_metrics(t, t, t_step_s=0.0, initial=1.0, reference=1.0)
    with pytest.raises(MetricError, match="NaN"):
        step_metrics(t, np.full_like(t, np.nan), t_step_s=0.0, initial=0.0, reference=1.0)
    with pytest.raises(MetricError, match="never changes"):
        multistep_metrics(t, t, np.ones_like(t))
    with pytest.raises(MetricError, match="before the event"):
        deflection_metrics(t, t, t_event_s=0.0, t_end_s=1.0, delays_s=(0.5,))


def _dithering_force(step_n: float) -> tuple[np.ndarray, np.ndarray]:
    """A first-order force step to ``step_n`` read through eq (40)'s ADC, then dithering between the two
    counts either side of the setpoint, alternately, as a loop that carries its rounding residual does."""
    t = np.arange(0.0, 6.0, 0.01)
    y = np.array([quantize_force_n(v) for v in step_n * first_order(t, 0.1)])
    below = quantize_force_n(step_n - 0.5 * FORCE_ADC_SLOPE_N)
    above = quantize_force_n(step_n + 0.5 * FORCE_ADC_SLOPE_N)
    late = t >= 2.0
    y[late] = np.where(np.arange(np.count_nonzero(late)) % 2 == 0, below, above)
    return t, y


def test_a_force_dithering_between_two_adc_counts_settles_within_one_count() -> None:
    """A 30 N step's 2 % band (+-0.60 N) is narrower than one ADC count (0.8437 N): with the band alone the
    dithering step never settles; with the band at least one sensor step it settles when the dither begins."""
    t, y = _dithering_force(30.0)
    assert max(abs(v - 30.0) for v in y[t >= 2.0]) > SETTLING_BAND * 30.0  # the dither leaves the 2 % band
    narrow = step_metrics(t, y, t_step_s=0.0, initial=0.0, reference=30.0)
    assert math.isnan(narrow.settling_s) or narrow.settling_s > 5.9  # leaves the band at the record's end
    floor = SENSOR_STEP["force"]
    wide = step_metrics(t, y, t_step_s=0.0, initial=0.0, reference=30.0, settling_floor=floor)
    assert wide.settling_band == pytest.approx(FORCE_ADC_SLOPE_N)
    assert wide.settling_s <= 2.0
    # a 90 N step's 2 % (1.8 N) is wider than a count: the floor changes nothing there
    t, y = _dithering_force(90.0)
    plain = step_metrics(t, y, t_step_s=0.0, initial=0.0, reference=90.0)
    floored = step_metrics(t, y, t_step_s=0.0, initial=0.0, reference=90.0, settling_floor=floor)
    assert floored.settling_s == plain.settling_s and floored.settling_band == pytest.approx(1.8)


def test_the_steady_state_is_read_at_the_end_of_the_segment() -> None:
    """e_ss is the mean over the segment's last STEADY_WINDOW_S, and the metrics say when that ends."""
    t = np.arange(0.0, 18.0, 0.01)
    y = first_order(t, 0.2) * (1.0 - 0.01 * np.exp(-t / 5.0))  # a slow 1 % creep towards the reference
    m = step_metrics(t, y, t_step_s=1.0, initial=0.0, reference=1.0)
    assert m.steady_end_s == pytest.approx(17.0 - 0.01, abs=1e-9)
    expected = 100 * np.mean(1.0 - y[t >= 17.99 - STEADY_WINDOW_S])
    assert m.ess_pct == pytest.approx(expected, rel=1e-6)
    short = step_metrics(t[t < 5.0], y[t < 5.0], t_step_s=1.0, initial=0.0, reference=1.0)
    assert short.ess_pct > 5 * m.ess_pct  # read at 4 s the creep is far from over


@pytest.mark.parametrize("seed", range(40))
def test_step_info_matches_python_control_on_noisy_responses(seed: int) -> None:
    """The report's step_info gives python-control's numbers (rise, settling, overshoot) on recorded-like
    responses: overshooting, short, dithering, noisy, rising and falling."""
    from bench.report.metrics import step_info

    rng = np.random.default_rng(seed)
    t = np.arange(0.0, 3.0, 0.01)
    final = float(rng.choice([-1.0, 1.0]) * rng.uniform(1.0, 80.0))
    zeta = rng.uniform(0.2, 1.5)
    wn = rng.uniform(3.0, 20.0)
    sys = control.tf([wn**2], [1.0, 2 * zeta * wn, wn**2])
    _, y = control.step_response(sys, t)
    y = final * rng.uniform(0.9, 1.05) * y + rng.normal(0.0, abs(final) * rng.uniform(0.0, 0.03), t.size)
    band, limits = rng.uniform(0.01, 0.05), (0.1, 0.9)
    if not np.any(np.sign(final) * (y - limits[1] * final) >= 0):
        y[-1] = final  # step_info needs both rise crossings
    ours = step_info(y, t, final, band, limits)
    info = control.step_info(y, t, yfinal=final, SettlingTimeThreshold=band, RiseTimeLimits=limits)
    expected = (info["RiseTime"], info["SettlingTime"], info["Overshoot"])
    np.testing.assert_allclose(ours, expected, rtol=0, atol=1e-12, equal_nan=True)
