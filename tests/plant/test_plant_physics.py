"""Physics of the nonlinear plant: conservation, leakage, bounds, stiction, clamping, valve modes, seeds.

Each test sets the parameters it relies on explicitly, so the tests hold for any calibration of the
defaults; expected values come from the physics (gas law, force balance), not from the code.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.plant import Plant, SensorParams, make_plant
from emulator.plant.flow import R_AIR_J_KG_K
from emulator.plant.physical import PhysicalPlant
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.presets import load_preset

R = dataclasses.replace
PA = 101_325.0
PS = 700_000.0
G = 9.81


BASE = load_preset("ideal_valves_and_supply")
"""The plant before its valve and supply mechanisms (docs/plant.md, "Presets"): each test here switches on
only what it tests, whatever the default plant (the paper fit's, every mechanism on) holds."""


def params(**sections: dict) -> PhysicalParams:
    """BASE with some fields of some sections replaced: params(valves={...})."""
    base = BASE
    return R(base, **{name: R(getattr(base, name), **fields) for name, fields in sections.items()})


FRICTION = {"static_n": 6.0, "coulomb_n": 4.0, "stribeck_velocity_mm_s": 10.0, "viscous_n_s_m": 40.0}
AIR = {"supply_pa": PS, "atmosphere_pa": PA, "polytropic_exponent": 1.0}
NO_LEAK = {"piston_kg_s_pa": 0.0, "rod_seal_kg_s_pa": 0.0}


def run(plant: Plant, duties: list[int]) -> np.ndarray:
    """Step through ``duties``; rows of (position mm, velocity mm/s, force N) after each step."""
    out = np.empty((len(duties), 3))
    for k, duty in enumerate(duties):
        plant.step(duty)
        out[k] = plant.position_mm, plant.velocity_mm_s, plant.force_n
    return out


def test_the_physical_plant_is_a_plant() -> None:
    assert isinstance(make_plant("nonlinear"), Plant)
    assert isinstance(make_plant(), PhysicalPlant)


def test_air_mass_is_conserved_with_valves_closed_and_no_leakage() -> None:
    # closed-centre valve at PWM 0 traps the air; an initial imbalance throws the rod about
    p = params(
        valves={"layout": "5/3"},
        leakage=NO_LEAK,
        air=AIR,
        friction=FRICTION,
        initial={"position_mm": 40.0, "pressure_1_pa": 5e5, "pressure_2_pa": 2e5},
    )
    plant = PhysicalPlant(p)
    m0 = plant.air_masses_kg
    pv0 = [pr * vol for pr, vol in zip(plant.pressures_pa, plant.volumes_m3, strict=True)]
    traj = run(plant, [0] * 300)
    assert np.ptp(traj[:, 0]) > 20.0  # the rod really moved
    m1, m2 = plant.air_masses_kg
    assert m1 == pytest.approx(m0[0], rel=1e-12) and m2 == pytest.approx(m0[1], rel=1e-12)
    # isothermal closed chambers: P V constant (Boyle), whatever the rod did
    pv = [pr * vol for pr, vol in zip(plant.pressures_pa, plant.volumes_m3, strict=True)]
    assert pv == pytest.approx(pv0, rel=1e-9)


def test_pressure_decays_with_leakage_at_the_rate_the_seal_conductance_gives() -> None:
    c_rod = 2e-10  # kg/(s Pa), large so that the decay is seen within a second
    p = params(
        valves={"layout": "5/3"},
        leakage={"piston_kg_s_pa": 0.0, "rod_seal_kg_s_pa": c_rod},
        air=AIR,
        initial={"position_mm": 100.0, "pressure_2_pa": 6e5, "clamped": True},
    )
    plant = PhysicalPlant(p)
    volume_2 = plant.volumes_m3[1]
    p2 = []
    for _ in range(100):
        plant.step(0)
        p2.append(plant.pressures_pa[1])
    assert all(b < a for a, b in itertools.pairwise(p2))  # monotonic decay
    # isothermal chamber, laminar leak: d(P - Pa)/dt = -(c R T / V) (P - Pa)
    tau = volume_2 / (c_rod * R_AIR_J_KG_K * p.air.temperature_k)
    expected = PA + (6e5 - PA) * math.exp(-1.0 / tau)
    assert p2[-1] == pytest.approx(expected, rel=0.01)


def test_piston_leak_equalises_the_chambers_and_conserves_their_air() -> None:
    p = params(
        valves={"layout": "5/3"},
        leakage={"piston_kg_s_pa": 1e-10, "rod_seal_kg_s_pa": 0.0},
        air=AIR,
        initial={"position_mm": 100.0, "pressure_1_pa": 6e5, "pressure_2_pa": 2e5, "clamped": True},
    )
    plant = PhysicalPlant(p)
    total = sum(plant.air_masses_kg)
    run(plant, [0] * 1500)
    p1, p2 = plant.pressures_pa
    assert abs(p1 - p2) < 1e3
    assert sum(plant.air_masses_kg) == pytest.approx(total, rel=1e-9)


duty_runs = st.lists(
    st.tuples(st.integers(min_value=-300, max_value=300), st.integers(min_value=1, max_value=40)),
    min_size=1,
    max_size=12,
)


@settings(max_examples=20, deadline=None)
@given(
    duty_runs,
    st.sampled_from(["horizontal", "vertical", "vertical_rod_up"]),
    st.sampled_from([0.0, 3.0]),
    st.sampled_from(["3/2", "5/3"]),
)
def test_rod_stays_within_the_stroke_and_the_state_stays_finite(runs, mounting, payload, layout) -> None:
    p = params(mechanics={"mounting": mounting, "payload_kg": payload}, valves={"layout": layout})
    plant = PhysicalPlant(p)
    ceiling = 4.0 * p.air.supply_pa
    for duty, hold in runs:
        for _ in range(hold):
            plant.step(duty)
            assert 0.0 <= plant.position_mm <= p.cylinder.stroke_mm
            assert 0 <= plant.position_counts <= round(p.cylinder.stroke_mm / 0.01)
            p1, p2 = plant.pressures_pa
            assert 0.05 * PA <= p1 <= ceiling and 0.05 * PA <= p2 <= ceiling
            assert math.isfinite(plant.velocity_mm_s) and math.isfinite(plant.force_n)


@settings(max_examples=20, deadline=None)
@given(duty_runs, st.sampled_from(["3/2", "5/3"]), st.sampled_from(["switched", "averaged"]))
def test_force_never_exceeds_what_the_supply_can_produce(runs, layout, mode) -> None:
    # clamped: chambers only exchange air with reservoirs at Pa and Ps, so Pa <= P <= Ps
    p = params(valves={"layout": layout, "mode": mode}, air=AIR, initial={"clamped": True})
    plant = PhysicalPlant(p)
    push, pull = (PS - PA) * p.area_1_m2, (PS - PA) * p.area_2_m2
    for duty, hold in runs:
        for _ in range(hold):
            plant.step(duty)
            assert -pull - 1e-6 <= plant.force_n <= push + 1e-6
            assert all(PA - 1.0 <= pr <= PS + 1.0 for pr in plant.pressures_pa)
            assert plant.velocity_mm_s == 0.0


def test_full_pwm_blocked_force_is_the_supply_times_the_piston_area() -> None:
    p = params(air=AIR, initial={"clamped": True})
    plant = PhysicalPlant(p)
    run(plant, [255] * 300)
    assert plant.force_n == pytest.approx((PS - PA) * p.area_1_m2, rel=1e-3)
    run(plant, [-255] * 300)
    assert plant.force_n == pytest.approx(-(PS - PA) * p.area_2_m2, rel=1e-3)
    plant.set_supply_pa(400_000.0)
    run(plant, [255] * 300)
    assert plant.force_n == pytest.approx((400_000.0 - PA) * p.area_1_m2, rel=1e-3)


def test_payload_held_by_pressure_alone_sinks_by_stiction_limited_creep() -> None:
    # rod down, 3 kg hanging, air trapped in the rod chamber by the closed-centre valve, leaky rod seal
    payload, moving = 3.0, 0.25
    base = {
        "valves": {"layout": "5/3"},
        "air": AIR,
        "friction": FRICTION,
        "mechanics": {"mounting": "vertical", "payload_kg": payload, "moving_mass_kg": moving},
    }
    area_2 = PhysicalParams().area_2_m2
    p_hold = PA + (payload + moving) * G / area_2  # P2 A2 = Pa A2 + m g (chamber 1 at Pa)
    start = {"position_mm": 50.0, "pressure_1_pa": PA, "pressure_2_pa": p_hold}
    leaky = PhysicalPlant(
        params(**base, leakage={"piston_kg_s_pa": 0.0, "rod_seal_kg_s_pa": 2e-11}, initial=start)
    )
    tight = PhysicalPlant(params(**base, leakage=NO_LEAK, initial=start))
    traj = run(leaky, [0] * 2000)
    still = run(tight, [0] * 2000)
    assert np.ptp(still[:, 0]) == 0.0  # no leak: the trapped air holds it for good
    sink = traj[-1, 0] - traj[0, 0]
    assert sink > 1.0  # the leak lets it sink ...
    stuck = np.mean(traj[:, 1] == 0.0)
    slips = np.count_nonzero(np.diff((traj[:, 1] != 0.0).astype(int)) == 1)
    assert stuck > 0.5 and slips >= 3  # ... by stick-slip: held by stiction most of the time
    assert np.all(np.diff(traj[:, 0]) >= -1e-9)  # and only downwards (+x)


def test_clamped_rod_has_zero_velocity_and_keeps_its_position() -> None:
    plant = PhysicalPlant(params(air=AIR))
    run(plant, [200] * 15)
    plant.set_clamped(True)
    held = plant.position_mm
    traj = run(plant, [255] * 20 + [-255] * 20 + [90] * 20)
    assert np.all(traj[:, 0] == held) and np.all(traj[:, 1] == 0.0)
    assert np.ptp(traj[:, 2]) > 100.0  # the pressures (force) still respond
    plant.set_clamped(False)
    run(plant, [-255] * 30)
    assert plant.position_mm < held


# Averaging the valve duty is exact in the mean when the chambers are slow against the PWM period;
# these valves (the prototype's, C 0.074 / 0.027 dm^3/(s bar)) give chamber time constants of tens of
# PWM periods. (With the calibrated fast valves the pressure swings within each period and the modes
# differ by about 10 %: docs/plant.md.)
SLOW_VALVES = {
    "c_supply_1_dm3_s_bar": 0.074,
    "c_exhaust_1_dm3_s_bar": 0.027,
    "c_supply_2_dm3_s_bar": 0.074,
    "c_exhaust_2_dm3_s_bar": 0.027,
}


@pytest.mark.parametrize("duty", [70, 150, -120])
def test_averaged_and_switched_valves_agree_in_the_mean_clamped(duty: int) -> None:
    forces = {}
    for mode in ("switched", "averaged"):
        valves = {"mode": mode, **SLOW_VALVES}
        plant = PhysicalPlant(params(valves=valves, air=AIR, initial={"clamped": True}))
        traj = run(plant, [duty] * 300)
        forces[mode] = traj[100:, 2].mean()
    assert forces["averaged"] == pytest.approx(forces["switched"], rel=0.05, abs=2.0)


def test_averaged_and_switched_valves_agree_in_the_mean_free() -> None:
    speeds = {}
    for mode in ("switched", "averaged"):
        plant = PhysicalPlant(
            params(
                valves={"mode": mode, **SLOW_VALVES},
                air=AIR,
                initial={"position_mm": 20.0, "pressure_1_pa": PA, "pressure_2_pa": PS},
            )
        )
        traj = run(plant, [150] * 60)
        speeds[mode] = (traj[50, 0] - traj[20, 0]) / 0.3
    assert speeds["switched"] > 20.0
    assert speeds["averaged"] == pytest.approx(speeds["switched"], rel=0.05)


def test_same_seed_gives_identical_output_and_another_seed_does_not() -> None:
    p = params(sensors={"position_noise_counts": 1.5, "force_noise_n": 0.5})
    duties = [120] * 30 + [-200] * 30
    readings = []
    for seed in (11, 11, 12):
        plant = make_plant("nonlinear", p, seed=seed)
        got = []
        for duty in duties:
            plant.step(duty)
            got.append((plant.position_counts, plant.force_count, plant.position_mm))
        readings.append(got)
    assert readings[0] == readings[1]
    assert [r[:2] for r in readings[0]] != [r[:2] for r in readings[2]]
    assert [r[2] for r in readings[0]] == [r[2] for r in readings[2]]  # noise is in the sensors only
    assert SensorParams().position_noise_counts == 0.0


@pytest.mark.parametrize(("mounting", "end_mm"), [("vertical", 200.0), ("vertical_rod_up", 0.0)])
def test_gravity_acts_along_the_rod_when_vertical(mounting: str, end_mm: float) -> None:
    # vented chambers (3/2 valves at PWM 0): a 3 kg payload outweighs stiction and slides to the end
    plant = PhysicalPlant(params(mechanics={"mounting": mounting, "payload_kg": 3.0}, friction=FRICTION))
    run(plant, [0] * 200)
    assert plant.position_mm == end_mm
    flat = PhysicalPlant(params(mechanics={"mounting": "horizontal", "payload_kg": 3.0}, friction=FRICTION))
    run(flat, [0] * 200)
    assert flat.position_mm == 100.0


def test_valve_dead_zone_from_the_opening_delay() -> None:
    p = params(
        valves={
            "pwm_period_s": 0.01,
            "opening_delay_1_s": 0.0016,
            "opening_delay_2_s": 0.0016,
            "closing_delay_1_s": 0.001,
            "closing_delay_2_s": 0.001,
        },
        air=AIR,
        initial={"clamped": True},
    )
    dead_zone = 255 * 0.0016 / 0.01  # 40.8 counts: a shorter pulse never opens the valve
    below, above = PhysicalPlant(p), PhysicalPlant(p)
    run(below, [math.floor(dead_zone)] * 100)
    run(above, [math.ceil(dead_zone)] * 100)
    assert abs(below.force_n) < 1e-6
    assert above.force_n > 5.0


def test_attaching_a_payload_to_a_moving_rod_conserves_momentum() -> None:
    plant = PhysicalPlant(
        params(air=AIR, friction=FRICTION, mechanics={"moving_mass_kg": 0.25}, initial={"position_mm": 20.0})
    )
    run(plant, [255] * 5)
    v_before = plant.velocity_mm_s
    assert v_before > 0.0
    plant.set_payload_kg(0.75)
    assert plant.velocity_mm_s == pytest.approx(v_before * 0.25 / 1.0)
    with pytest.raises(ValueError, match="payload_kg"):
        plant.set_payload_kg(float("nan"))


def test_fixed_step_matches_a_much_finer_step() -> None:
    # from a rod held between pressurised chambers (no unbalanced start: a 120 N slam in the first
    # millisecond is where a fixed step's error concentrates)
    p = _held(params(air=AIR), 100.0)
    duties = ([255] * 25 + [-255] * 25) * 2
    coarse = run(PhysicalPlant(p), duties)
    fine = run(PhysicalPlant(R(p, integrator=R(p.integrator, max_step_s=2e-5))), duties)
    assert np.max(np.abs(coarse[:, 0] - fine[:, 0])) < 0.1  # mm, over 1 s of full-speed strokes


def test_stiff_laminar_flow_at_tiny_volume_neither_rings_nor_overshoots() -> None:
    # a 0.2 cm^3 dead volume behind large valves: the filling chamber's flow is very stiff at 1 ms
    p = params(
        cylinder={"dead_volume_1_cm3": 0.2},
        valves={"c_supply_1_dm3_s_bar": 2.0, "c_exhaust_1_dm3_s_bar": 2.0},
        air=AIR,
        leakage=NO_LEAK,
        initial={"position_mm": 0.0, "clamped": True},
    )
    plant = PhysicalPlant(p)
    p1 = []
    for _ in range(50):
        plant.step(255)
        p1.append(plant.pressures_pa[0])
    assert all(b >= a for a, b in itertools.pairwise(p1))
    assert p1[-1] == pytest.approx(PS, rel=1e-9) and max(p1) <= PS
    down = []
    for _ in range(20):  # and back to the exhaust: monotonic down to atmosphere, never below
        plant.step(0)
        down.append(plant.pressures_pa[0])
    assert all(b <= a for a, b in itertools.pairwise(down)) and min(down) >= PA
    assert down[-1] == pytest.approx(PA, rel=1e-9)


# -- where the speed comes from ------------------------------------------------------------------------
RHO_R_T0 = 1.185 * 287.05 * 293.15  # rho0 R T0 (ISO 8778): a choked conductance C passes C rho0 R T0 m^3/s


def _held(p: PhysicalParams, position_mm: float) -> PhysicalParams:
    """``p`` started at ``position_mm`` as a rod held between pressurised chambers: chamber 2 at supply,
    chamber 1 at the pressure that balances it (no lunge out of vented chambers)."""
    p2 = p.air.supply_pa
    p1 = (p2 * p.area_2_m2 + p.air.atmosphere_pa * p.rod_area_m2) / p.area_1_m2
    return R(p, initial=R(p.initial, position_mm=position_mm, pressure_1_pa=p1, pressure_2_pa=p2))


def _speed_through_mid_stroke(p: PhysicalParams, duty: int) -> float:
    """Mean speed (mm/s, positive either way) over the 30 mm around mid-stroke at ``duty``, from a held
    rod 70 mm before it."""
    sign = 1 if duty > 0 else -1
    plant = PhysicalPlant(_held(p, 100.0 - sign * 70.0))
    lo, hi = 85.0, 115.0
    times, xs = [], []
    for k in range(300):
        plant.step(duty)
        x = plant.position_mm
        if lo <= x <= hi:
            times.append(k * plant.ts_s)
            xs.append(x)
    assert len(xs) >= 5, "the rod did not pass mid-stroke"
    return abs(float(np.polyfit(times, xs, 1)[0]))


def test_meter_out_speed_is_the_choked_exhaust_flow_over_the_piston_area() -> None:
    # a large supply, a small exhaust (a meter-out restriction) and little friction: the exhausting chamber
    # stays above the critical ratio, so its outflow is choked, C rho0 R T0 in volume at any pressure, and
    # the rod moves at that volume flow over the area it sweeps
    c_e = 0.03
    p = params(
        valves={
            "c_supply_1_dm3_s_bar": 0.4,
            "c_supply_2_dm3_s_bar": 0.4,
            "c_exhaust_1_dm3_s_bar": c_e,
            "c_exhaust_2_dm3_s_bar": c_e,
        },
        friction={"static_n": 3.0, "coulomb_n": 2.0, "viscous_n_s_m": 30.0},
        leakage=NO_LEAK,
        air=AIR,
    )
    q_m3_s = c_e * 1e-8 * RHO_R_T0
    assert _speed_through_mid_stroke(p, 255) == pytest.approx(q_m3_s / p.area_2_m2 * 1e3, rel=0.05)
    assert _speed_through_mid_stroke(p, -255) == pytest.approx(q_m3_s / p.area_1_m2 * 1e3, rel=0.05)


def test_the_plant_before_the_mechanisms_moves_at_the_speed_its_air_flow_allows_not_its_friction() -> None:
    # (the paper_fit preset's viscous friction, 147 N s/m, takes 21 % of the maximum force at full speed)
    p = BASE
    half = R(p, friction=R(p.friction, viscous_n_s_m=0.5 * p.friction.viscous_n_s_m))
    friction = PhysicalPlant(p).friction
    for duty in (255, -255):
        speed = _speed_through_mid_stroke(p, duty)
        assert 120.0 < speed < 190.0  # eq 6's velocity gain: about 155 mm/s at PWM 255
        # halving the viscous coefficient changes the speed by less than 10 %: the flow sets it
        assert _speed_through_mid_stroke(half, duty) == pytest.approx(speed, rel=0.10)
        # and friction at that speed takes less than 20 % of the maximum force
        assert abs(friction.force_n(speed / 1000.0, 0.0)) < 0.2 * p.max_push_force_n


def test_a_stroke_out_of_vented_chambers_lunges_and_the_next_one_does_not() -> None:
    # at rest the 3/2 valves vent both chambers: the first full stroke runs against no back-pressure (the
    # speed then only friction limits) until the piston has compressed the exhausting chamber; once both
    # chambers are pressurised, a stroke runs at the speed the exhaust allows from its start
    p = BASE
    plant = PhysicalPlant(R(p, initial=R(p.initial, position_mm=60.0)))
    steady = _speed_through_mid_stroke(p, 255)
    first = run(plant, [255] * 40)
    assert first[:, 1].max() > 2.0 * steady  # the lunge
    run(plant, [-255] * 60)  # back, through pressurised chambers
    second = run(plant, [255] * 40)
    moving = second[(second[:, 0] > 90.0) & (second[:, 0] < 150.0), 1]
    assert moving.size > 5 and moving.max() < 1.3 * steady
    assert np.median(moving) == pytest.approx(steady, rel=0.15)
