"""The knee rule (bench.calibration.knee) and the model's speed gain (bench.calibration.model)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bench.calibration import CalibrationError, ModelError, eq6_model, knee_from_speed_curve, velocity_model
from bench.identify.paper import paper_model

EQ6_GAIN = 0.61044  # docs/paper.md, ARX models: 0.0061 mm per sample per count at Ts = 0.01 s


def test_eq6_moves_0_61_mm_s_per_count() -> None:
    model = eq6_model()
    assert model.speed_gain_mm_s_per_pwm == pytest.approx(EQ6_GAIN, rel=1e-4)
    assert model.integrator_pole == pytest.approx(0.9987, abs=1e-4)
    assert model.speed_mm_s(180) == pytest.approx(109.88, abs=0.01)
    assert model.source == "eq (6)"


def test_the_gain_scales_with_the_sample_time_and_b() -> None:
    arx = paper_model("position")
    slow = velocity_model(tuple(arx.a), tuple(2.0 * arx.b), 0.02, "test")
    assert slow.speed_gain_mm_s_per_pwm == pytest.approx(EQ6_GAIN, rel=1e-4)


def test_models_that_do_not_integrate_are_refused() -> None:
    force = paper_model("force")  # eq 7: DC gain 1.6 N per count, poles well inside the unit circle
    with pytest.raises(ModelError, match="not a near-integrating position model"):
        velocity_model(tuple(force.a), tuple(force.b), 0.01, "eq (7)")
    # a resonant pair nearest z = 1
    a = tuple(np.real(np.poly([0.9 + 0.3j, 0.9 - 0.3j]))[1:])
    with pytest.raises(ModelError, match="nearest z = 1"):
        velocity_model(a, (0.001, 0.0), 0.01, "resonant")


def test_a_model_that_retracts_on_positive_pwm_is_refused() -> None:
    arx = paper_model("position")
    with pytest.raises(ModelError, match="must be positive"):
        velocity_model(tuple(arx.a), tuple(-arx.b), 0.01, "inverted")


@pytest.mark.parametrize(
    ("a", "b", "ts", "match"),
    [((), (0.001,), 0.01, "needs coefficients"), ((-1.0,), (math.nan,), 0.01, "finite"),
     ((-1.0,), (0.001,), 0.0, "sample time"), ((-1.0,), (0.001,), True, "sample time")],
)  # fmt: skip
def test_bad_coefficients_are_named(
    a: tuple[float, ...], b: tuple[float, ...], ts: float, match: str
) -> None:
    with pytest.raises(ModelError, match=match):
        velocity_model(a, b, ts, "file x")


def test_a_plant_linear_in_the_duty_puts_the_knee_at_the_knee_command() -> None:
    # the linear plant (eq 6 itself): speed = gain x duty, no dead zone
    curve = [(d, EQ6_GAIN * d) for d in (20, 60, 120, 170, 190, 255)]
    knee = knee_from_speed_curve(curve, deadzone_pwm=0, speed_gain_mm_s_per_pwm=EQ6_GAIN)
    assert knee.reached and knee.pwm == 180 and knee.command_pwm == 180
    assert knee.duty_pwm_exact == pytest.approx(180.0)
    assert knee.bracket_pwm == (170, 190)


def test_the_knee_is_interpolated_between_the_duties_that_bracket_the_models_speed() -> None:
    curve = [(43, 102.4), (46, 107.7), (50, 112.2), (60, 119.7), (255, 146.8)]
    knee = knee_from_speed_curve(curve, deadzone_pwm=40, speed_gain_mm_s_per_pwm=EQ6_GAIN)
    assert knee.target_speed_mm_s == pytest.approx(109.88, abs=0.01)
    assert knee.bracket_pwm == (46, 50)
    assert knee.duty_pwm_exact == pytest.approx(46 + (109.88 - 107.7) / (112.2 - 107.7) * 4, abs=0.01)
    assert knee.pwm == 48


def test_a_knee_below_the_first_duty_uses_zero_speed_at_the_dead_zone() -> None:
    curve = [(50, 120.0), (80, 130.0)]
    knee = knee_from_speed_curve(curve, deadzone_pwm=40, speed_gain_mm_s_per_pwm=EQ6_GAIN)
    assert knee.bracket_pwm == (40, 50)
    assert knee.pwm == round(40 + 109.88 / 120.0 * 10)
    # never at or below the dead zone (the firmware needs dz < p_k)
    fast = knee_from_speed_curve([(41, 1000.0)], deadzone_pwm=40, speed_gain_mm_s_per_pwm=EQ6_GAIN)
    assert fast.pwm == 41


def test_a_curve_that_never_reaches_the_models_speed_puts_the_knee_at_254() -> None:
    knee = knee_from_speed_curve([(50, 40.0), (255, 90.0)], deadzone_pwm=40, speed_gain_mm_s_per_pwm=EQ6_GAIN)
    assert not knee.reached and knee.pwm == 254
    assert knee.duty_pwm_exact is None and knee.bracket_pwm is None


def test_the_first_crossing_counts_when_the_curve_is_not_monotonic() -> None:
    curve = [(45, 100.0), (50, 115.0), (55, 105.0), (60, 120.0)]
    knee = knee_from_speed_curve(curve, deadzone_pwm=40, speed_gain_mm_s_per_pwm=EQ6_GAIN)
    assert knee.bracket_pwm == (45, 50)


def test_no_measured_point_is_an_error_and_bad_arguments_are_refused() -> None:
    with pytest.raises(CalibrationError, match="no duty above the dead zone"):
        knee_from_speed_curve([(30, 50.0)], deadzone_pwm=40, speed_gain_mm_s_per_pwm=EQ6_GAIN)
    with pytest.raises(ValueError, match=r"1\.\.254"):
        knee_from_speed_curve(
            [(50, 50.0)], deadzone_pwm=40, speed_gain_mm_s_per_pwm=EQ6_GAIN, knee_command_pwm=255
        )
    with pytest.raises(ValueError, match="positive"):
        knee_from_speed_curve([(50, 50.0)], deadzone_pwm=40, speed_gain_mm_s_per_pwm=0.0)


def test_the_gain_is_the_identifications_velocity_gain() -> None:
    from bench.identify.arx import ArxModel, velocity_gain

    for a, b in (((-1.932, 1.09, -0.1577), (0.001269, 0.0004517, -0.0003498)), ((-1.5, 0.5), (0.002, 0.001))):
        arx = ArxModel(a=np.array(a), b=np.array(b), nk=1, loss=math.nan, n_samples=0)
        assert velocity_model(a, b, 0.01, "x").speed_gain_mm_s_per_pwm == pytest.approx(
            velocity_gain(arx) / 0.01
        )
