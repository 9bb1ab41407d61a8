"""Plant parameters: validation naming the parameter, TOML/JSON round trips, the eq (40) sensor helpers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.plant import (
    InvalidParameterError,
    LinearParams,
    count_to_force_n,
    force_n_to_count,
    load_params,
    make_plant,
    save_params,
)
from emulator.plant.params import params_from_mapping
from emulator.plant.physical_params import (
    AirParams,
    CylinderParams,
    FrictionParams,
    MechanicsParams,
    PhysicalParams,
    ValveParams,
)
from emulator.plant.presets import PREVIOUS_DEFAULT, load_preset


@pytest.mark.parametrize(
    ("build", "name"),
    [
        (lambda: MechanicsParams(moving_mass_kg=-0.1), "mechanics.moving_mass_kg"),
        (lambda: MechanicsParams(payload_kg=-3.0), "mechanics.payload_kg"),
        (lambda: AirParams(supply_pa=90_000.0), "air.supply_pa"),
        (lambda: CylinderParams(stroke_mm=0.0), "cylinder.stroke_mm"),
        (lambda: CylinderParams(rod_mm=20.0), "cylinder.rod_mm"),
        (lambda: FrictionParams(coulomb_n=9.0, static_n=6.0), "friction.coulomb_n"),
        (lambda: ValveParams(layout="4/2"), "valves.layout"),
        (lambda: ValveParams(opening_delay_1_s=0.2), "valves.opening_delay_1_s"),
        (lambda: ValveParams(critical_ratio=float("nan")), "valves.critical_ratio"),
        (lambda: MechanicsParams(mounting="sideways"), "mechanics.mounting"),
    ],
)
def test_invalid_parameter_is_refused_naming_it(build, name: str) -> None:
    with pytest.raises(InvalidParameterError) as info:
        build()
    assert info.value.name == name
    assert name in str(info.value)


def test_pwm_period_outside_10_hz_to_10_khz_is_refused() -> None:
    for period in (0.0001, 0.2):
        with pytest.raises(InvalidParameterError, match=r"valves\.pwm_period_s"):
            PhysicalParams(valves=ValveParams(pwm_period_s=period))


def test_initial_position_outside_the_stroke_is_refused() -> None:
    base = PhysicalParams()
    with pytest.raises(InvalidParameterError, match=r"initial\.position_mm"):
        dataclasses.replace(base, initial=dataclasses.replace(base.initial, position_mm=250.0))


def test_file_errors_name_the_key(tmp_path: Path) -> None:
    path = tmp_path / "bad.toml"
    path.write_text('kind = "nonlinear"\n[mechanics]\nmoving_mass_kg = -1.0\n', encoding="utf-8")
    with pytest.raises(InvalidParameterError, match=r"mechanics\.moving_mass_kg"):
        load_params(path)
    path.write_text('kind = "nonlinear"\n[cylinder]\nbore_mm = "16"\n', encoding="utf-8")
    with pytest.raises(InvalidParameterError, match=r"cylinder\.bore_mm"):
        load_params(path)
    path.write_text('kind = "nonlinear"\n[cylinder]\nbore_inch = 0.6\n', encoding="utf-8")
    with pytest.raises(InvalidParameterError, match=r"cylinder\.bore_inch"):
        load_params(path)
    path.write_text('kind = "hydraulic"\n', encoding="utf-8")
    with pytest.raises(InvalidParameterError, match="kind"):
        load_params(path)


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_physical_params_round_trip(tmp_path: Path, suffix: str) -> None:
    base = PhysicalParams()
    params = dataclasses.replace(
        base,
        mechanics=dataclasses.replace(base.mechanics, payload_kg=3.0, mounting="vertical"),
        valves=dataclasses.replace(base.valves, layout="5/3", mode="averaged"),
        initial=dataclasses.replace(base.initial, clamped=True),
    )
    path = tmp_path / f"plant{suffix}"
    save_params(path, params)
    assert load_params(path) == params


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_linear_params_round_trip(tmp_path: Path, suffix: str) -> None:
    params = LinearParams(initial_position_mm=42.5)
    path = tmp_path / f"linear{suffix}"
    save_params(path, params)
    loaded = load_params(path)
    assert loaded == params
    assert make_plant("linear", loaded).position_mm == 42.5


def test_a_partial_file_keeps_the_defaults_for_the_rest(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text('kind = "nonlinear"\n[cylinder]\nbore_mm = 20.0\n', encoding="utf-8")
    params = load_params(path)
    assert params.cylinder.bore_mm == 20.0
    assert params.valves == PhysicalParams().valves
    assert params.max_push_force_n > PhysicalParams().max_push_force_n  # a bigger bore pushes harder


def test_make_plant_refuses_an_unknown_kind_and_the_wrong_params() -> None:
    with pytest.raises(InvalidParameterError, match="kind"):
        make_plant("pneumatic")
    with pytest.raises(TypeError):
        make_plant("linear", PhysicalParams())
    with pytest.raises(InvalidParameterError, match="kind"):
        params_from_mapping({})


@settings(max_examples=200, deadline=None)
@given(st.floats(min_value=-758.0, max_value=968.0, allow_nan=False))
def test_force_count_round_trip_within_half_a_count(force_n: float) -> None:
    count = force_n_to_count(force_n)
    assert -1024 <= count <= 1023
    assert abs(count_to_force_n(count) - force_n) <= 0.8437 / 2 + 1e-9


def test_force_count_follows_eq40_and_clips_at_the_adc_range() -> None:
    assert count_to_force_n(0) == pytest.approx(104.9074)
    assert force_n_to_count(104.9074 - 0.8437 * 100) == 100
    assert force_n_to_count(1e6) == -1024
    assert force_n_to_count(-1e6) == 1023
    assert force_n_to_count(120.0) < force_n_to_count(0.0)  # more force, lower count (eq 40)


PRESET = load_preset(PREVIOUS_DEFAULT)


def test_the_previous_default_is_kept_as_a_preset_whose_speed_friction_sets() -> None:
    # the calibrated default of main 62b62a1, for tests of workflows tuned on it: its full-PWM speed is set
    # by viscous friction, not by the air flow (half the coefficient, nearly twice the speed)
    params = PRESET
    assert isinstance(params, PhysicalParams) and params != PhysicalParams()
    speeds = []
    for viscous in (params.friction.viscous_n_s_m, 0.5 * params.friction.viscous_n_s_m):
        p = dataclasses.replace(
            params,
            friction=dataclasses.replace(params.friction, viscous_n_s_m=viscous),
            initial=dataclasses.replace(params.initial, position_mm=20.0),
        )
        plant = make_plant("nonlinear", p)
        for _ in range(40):
            plant.step(255)
        speeds.append(plant.velocity_mm_s)
    assert speeds[1] > 1.7 * speeds[0]
