"""Steady speed from a stroke record (bench.calibration.speed) on synthetic strokes: exact ramps, a noisy
encoder, lost samples, a rod still accelerating, strokes that never cross the window."""

from __future__ import annotations

import numpy as np
import pytest

from bench.calibration import (
    CalibrationError,
    SpeedCurve,
    SpeedPoint,
    StrokeMissed,
    default_duties,
    speed_duties,
    steady_speed,
)
from bench.calibration.speed import StrokeSpeed

TS = 0.01
WINDOW = (98.0, 128.0)


def _stroke(speed_mm_s: float, start_mm: float, n: int, direction: int = 1) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * TS
    return t, start_mm + direction * speed_mm_s * t


def test_a_ramp_gives_its_slope() -> None:
    t, x = _stroke(84.7, 30.0, 200)
    result = steady_speed(t, x, direction=1, duty_pwm=45, window_mm=WINDOW)
    assert result.speed_mm_s == pytest.approx(84.7, rel=1e-9)
    assert result.samples == pytest.approx(30.0 / (84.7 * TS), abs=1.5)
    assert result.residual_mm == pytest.approx(0.0, abs=1e-9)
    assert result.half_speeds_mm_s == pytest.approx((84.7, 84.7))


def test_a_retracting_stroke_has_a_positive_speed_in_its_direction() -> None:
    t, x = _stroke(130.6, 170.0, 200, direction=-1)
    result = steady_speed(t, x, direction=-1, duty_pwm=45, window_mm=(72.0, 102.0))
    assert result.speed_mm_s == pytest.approx(130.6)
    assert result.direction == -1


def test_a_noisy_quantised_encoder_still_gives_the_speed_within_half_a_percent() -> None:
    rng = np.random.default_rng(11)
    t, x = _stroke(96.2, 30.0, 200)
    counts = np.round((x + rng.normal(0.0, 0.03, x.size)) / 0.01)  # 3 counts of noise, 0.01 mm counts
    result = steady_speed(t, counts * 0.01, direction=1, duty_pwm=50, window_mm=WINDOW)
    assert result.speed_mm_s == pytest.approx(96.2, rel=5e-3)
    assert 0.01 < result.residual_mm < 0.06


def test_lost_samples_only_thin_the_fit() -> None:
    t, x = _stroke(120.0, 30.0, 200)
    keep = np.ones(t.size, dtype=bool)
    keep[90:97] = False  # a telemetry gap inside the window
    result = steady_speed(t[keep], x[keep], direction=1, duty_pwm=80, window_mm=WINDOW)
    assert result.speed_mm_s == pytest.approx(120.0)


def test_the_halves_show_a_rod_still_accelerating() -> None:
    t = np.arange(300) * TS
    x = 30.0 + 40.0 * t + 20.0 * t**2  # 40 mm/s + 40 mm/s^2
    result = steady_speed(t, x, direction=1, duty_pwm=60, window_mm=WINDOW)
    first, second = result.half_speeds_mm_s
    assert second > first * 1.05
    assert first < result.speed_mm_s < second


def test_only_the_last_crossing_of_the_entry_edge_counts() -> None:
    # the turn point holds the rod: it goes back and forth near the start before the stroke proper
    t1, x1 = _stroke(50.0, 60.0, 80)  # up to 100 mm: into the window
    t2, x2 = _stroke(50.0, x1[-1], 40, direction=-1)  # back below its entry
    t3, x3 = _stroke(100.0, x2[-1], 100)
    t = np.concatenate([t1, t2 + t1[-1] + TS, t3 + t1[-1] + t2[-1] + 2 * TS])
    x = np.concatenate([x1, x2, x3])
    result = steady_speed(t, x, direction=1, duty_pwm=60, window_mm=WINDOW)
    assert result.speed_mm_s == pytest.approx(100.0)


def test_a_stroke_that_never_crosses_the_window_is_an_error() -> None:
    t, x = _stroke(10.0, 90.0, 200)  # gets to 109.9 mm
    with pytest.raises(CalibrationError, match=r"never crossed 128 mm \(it got to 109.9"):
        steady_speed(t, x, direction=1, duty_pwm=45, window_mm=WINDOW)
    t, x = _stroke(10.0, 110.0, 200)  # a retraction that goes the wrong way
    with pytest.raises(
        CalibrationError, match=r"retracting stroke at duty 45 never crossed 98 mm \(it got to 110.00"
    ):
        steady_speed(t, x, direction=-1, duty_pwm=45, window_mm=WINDOW)


def test_too_few_samples_in_the_window_is_an_error() -> None:
    t, x = _stroke(1000.0, 90.0, 10)  # 10 mm per sample: 3 samples inside
    with pytest.raises(CalibrationError, match="at least 5"):
        steady_speed(t, x, direction=1, duty_pwm=255, window_mm=WINDOW)


def test_bad_arguments_are_refused() -> None:
    t, x = _stroke(100.0, 30.0, 200)
    with pytest.raises(ValueError, match="direction"):
        steady_speed(t, x, direction=0, duty_pwm=45, window_mm=WINDOW)
    with pytest.raises(ValueError, match="low < high"):
        steady_speed(t, x, direction=1, duty_pwm=45, window_mm=(128.0, 98.0))
    with pytest.raises(ValueError, match="one length"):
        steady_speed(t, x[:-1], direction=1, duty_pwm=45, window_mm=WINDOW)


def test_duties_inside_the_dead_zone_are_skipped_and_the_default_set_starts_above_it() -> None:
    assert speed_duties(40, [255, 30, 45, 45, 40, 41]) == ((41, 45, 255), (30, 40))
    with pytest.raises(ValueError, match=r"1\.\.255"):
        speed_duties(40, [0, 256])
    defaults = default_duties(40)
    assert defaults[0] == 43 and defaults[-1] == 255 and list(defaults) == sorted(set(defaults))
    assert max(default_duties(250)) == 255 and min(default_duties(250)) == 253


def test_a_point_has_a_mean_only_with_both_strokes() -> None:
    ext = StrokeSpeed(1, 45, 84.0, 30, 0.01, WINDOW, (84.0, 84.0))
    ret = StrokeSpeed(-1, 45, 130.0, 23, 0.01, (72.0, 102.0), (130.0, 130.0))
    missed = StrokeMissed(-1, 45, "stalled")
    curve = SpeedCurve((SpeedPoint(45, ext, ret), SpeedPoint(50, ext, missed)), skipped_pwm=(30,))
    assert curve.measured() == ((45, 107.0),)
    assert [p.duty_pwm for p in curve] == [45, 50]
