"""The rest criterion (bench.calibration.rest) and the stroke geometry (bench.calibration.geometry)."""

from __future__ import annotations

import numpy as np
import pytest

from bench.calibration import GeometryError, rest_state, stroke_geometry
from bench.calibration.geometry import needed_stroke_mm

TS = 0.01


def test_a_force_still_decaying_is_not_at_rest_until_its_drift_is_small() -> None:
    t = np.arange(400) * TS
    force = 20.0 * np.exp(-t / 0.8)  # a chamber venting with the default plant's time constant
    x = np.full(t.size, 100.0)
    early = rest_state(t[:100], x[:100], force[:100])
    late = rest_state(t, x, force)
    assert not early.settled and early.force_drift_n > 1.0
    assert late.settled and late.force_drift_n < 0.25
    assert late.force_n == pytest.approx(float(np.mean(force[-30:])))


def test_a_moving_rod_is_not_at_rest() -> None:
    t = np.arange(100) * TS
    state = rest_state(t, 100.0 + 0.1 * t, np.zeros(t.size))
    assert not state.settled and state.position_drift_mm == pytest.approx(0.03, abs=1e-3)


def test_noise_alone_is_rest() -> None:
    rng = np.random.default_rng(5)
    t = np.arange(60) * TS
    state = rest_state(t, 100.0 + rng.normal(0, 0.01, 60), rng.normal(0.0, 0.3, 60))
    assert state.settled


def test_a_record_shorter_than_two_windows_is_not_at_rest() -> None:
    t = np.arange(40) * TS
    assert not rest_state(t, np.full(40, 100.0), np.zeros(40)).settled
    assert not rest_state([], [], []).settled
    with pytest.raises(ValueError, match="one length"):
        rest_state(t, np.zeros(39), np.zeros(40))


def test_the_default_soft_limits_leave_room_for_every_margin() -> None:
    g = stroke_geometry(2.0, 198.0)
    assert g.guard_mm == (7.0, 193.0)
    assert g.turn_mm == (27.0, 173.0)
    assert g.extend_window_mm == (98.0, 128.0) and g.window(1) == g.extend_window_mm
    assert g.retract_window_mm == (72.0, 102.0) and g.window(-1) == g.retract_window_mm
    assert g.turn(1) == 27.0 and g.turn(-1) == 173.0
    assert g.centre_mm == 100.0
    assert g.extend_window_mm[0] - g.turn_mm[0] >= 60.0  # the run-up
    assert g.beyond_guard(193.5, 40) and not g.beyond_guard(193.5, -40) and not g.beyond_guard(100.0, 255)
    assert g.beyond_guard(6.0, -1) and not g.beyond_guard(6.0, 1)


def test_soft_limits_too_narrow_are_refused_before_anything_moves() -> None:
    with pytest.raises(
        GeometryError, match=r"SOFT_MIN 50 mm .. SOFT_MAX 150 mm leave 100 mm; .* need 185 mm"
    ):
        stroke_geometry(50.0, 150.0)
    assert needed_stroke_mm() == 185.0
    g = stroke_geometry(10.0, 195.0)  # exactly enough
    assert g.extend_window_mm[0] - g.turn_mm[0] == pytest.approx(60.0)
