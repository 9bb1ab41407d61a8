"""The linear plant reproduces the paper's eq (6) and (7) exactly, and honours the Plant interface."""

from __future__ import annotations

import control
import numpy as np
import pytest

from emulator.plant import LinearParams, Plant, SensorParams, count_to_force_n, make_plant

TS = 0.01
EQ6 = ([0.0, 0.001269, 0.0004517, -0.0003498], [1.0, -1.932, 1.09, -0.1577])
EQ7 = ([0.0, 0.04097, 0.04577, 0.01379], [1.0, -0.6513, -0.2287, -0.05708])


def _drive(plant: Plant, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outputs read before each step (sample k shows y(k)), as a sampled system is read."""
    pos, force = [], []
    for duty in u:
        pos.append(plant.position_mm)
        force.append(plant.force_n)
        plant.step(int(duty))
    return np.array(pos), np.array(force)


def test_linear_plant_reproduces_eq6_and_eq7_against_control_forced_response() -> None:
    rng = np.random.default_rng(7)
    u = np.repeat(rng.integers(-255, 256, size=80), 5).astype(float)
    plant = make_plant("linear")
    pos, force = _drive(plant, u)
    t = np.arange(u.size) * TS
    y6 = control.forced_response(control.tf(*EQ6, TS), T=t, U=u).outputs
    y7 = control.forced_response(control.tf(*EQ7, TS), T=t, U=u).outputs
    assert np.max(np.abs(pos - 100.0 - y6)) < 1e-9
    assert np.max(np.abs(force - y7)) < 1e-9


def test_duty_beyond_the_pwm_range_is_clipped_to_255() -> None:
    wide, clipped = make_plant("linear"), make_plant("linear")
    for duty in (400, -1000, 300, 255, -256):
        wide.step(duty)
        clipped.step(max(-255, min(255, duty)))
    assert wide.position_mm == clipped.position_mm
    assert wide.force_n == clipped.force_n


def test_sensors_quantise_the_truth() -> None:
    plant = make_plant("linear")
    for _ in range(30):
        plant.step(120)
    assert plant.position_counts == round(plant.position_mm / 0.01)
    assert abs(count_to_force_n(plant.force_count) - plant.force_n) <= 0.8437 / 2 + 1e-9


def test_clamp_freezes_position_while_the_force_model_runs_and_release_restarts_at_rest() -> None:
    plant = make_plant("linear")
    for _ in range(20):
        plant.step(200)
    plant.set_clamped(True)
    held = plant.position_mm
    forces = []
    for _ in range(50):
        plant.step(150)
        forces.append(plant.force_n)
        assert plant.position_mm == held
        assert plant.velocity_mm_s == 0.0
    assert forces[-1] > forces[0] > 0.0  # eq (7) still responds to +PWM
    plant.set_clamped(False)
    plant.step(0)
    assert plant.position_mm == held  # at rest: zero input keeps it there
    plant.step(255)
    plant.step(255)
    assert plant.position_mm > held


def test_positive_pwm_extends_and_pushes() -> None:
    plant = make_plant("linear")
    for _ in range(30):
        plant.step(255)
    # full-PWM speed of eq (6): velocity gain 0.0061 mm/sample/count, about 155 mm/s once the 29 ms lag
    # has settled (the 0.9987 pole then lets it sag by about 0.13 % per sample)
    assert plant.velocity_mm_s == pytest.approx(155.0, rel=0.06)
    assert plant.force_n > 0.0


def test_payload_and_supply_have_no_effect_but_are_validated() -> None:
    a, b = make_plant("linear"), make_plant("linear")
    b.set_payload_kg(3.0)
    b.set_supply_pa(500_000.0)
    for _ in range(30):
        a.step(100)
        b.step(100)
    assert a.position_mm == b.position_mm and a.force_n == b.force_n
    with pytest.raises(ValueError, match="payload_kg"):
        b.set_payload_kg(-1.0)
    with pytest.raises(ValueError, match="supply_pa"):
        b.set_supply_pa(50_000.0)


def test_linear_plant_is_a_plant_and_noise_is_seeded() -> None:
    params = LinearParams(sensors=SensorParams(position_noise_counts=2.0, force_noise_n=1.0))
    runs = []
    for seed in (5, 5, 6):
        plant = make_plant("linear", params, seed=seed)
        assert isinstance(plant, Plant)
        readings = []
        for _ in range(50):
            plant.step(80)
            readings.append((plant.position_counts, plant.force_count))
        runs.append(readings)
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_a_change_of_control_mode_restarts_both_models_at_rest_where_they_are() -> None:
    # a position hold drives eq 7 with its PWM (tens of newtons on the linear plant); the next control mode
    # starts from rest at the position reached and zero force, as the paper's per-experiment simulations do
    driven = make_plant("linear")
    for _ in range(80):
        driven.step(60)
    held_mm = driven.position_mm
    assert abs(driven.force_n) > 10.0
    driven.control_mode_changed()
    assert driven.position_mm == held_mm and driven.force_n == 0.0
    assert driven.force_count == make_plant("linear").force_count  # the sensor reads the restart at once
    fresh = make_plant("linear", LinearParams(initial_position_mm=held_mm))
    for u in (40, -25, 90, 0, 17):
        driven.step(u)
        fresh.step(u)
        assert driven.position_mm == pytest.approx(fresh.position_mm, abs=1e-9)
        assert driven.force_n == pytest.approx(fresh.force_n, abs=1e-12)


def test_the_physical_plant_carries_its_state_through_a_change_of_control_mode() -> None:
    a, b = make_plant("nonlinear"), make_plant("nonlinear")
    for _ in range(30):
        a.step(120)
        b.step(120)
    b.control_mode_changed()
    for _ in range(30):
        a.step(-80)
        b.step(-80)
    assert (a.position_mm, a.force_n) == (b.position_mm, b.force_n)
