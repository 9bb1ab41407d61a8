"""The plant's valve, supply and restriction mechanisms: each against the physics it models.

Expected values come from the mechanism's own physics (an armature's travel, Boyle's law, ISO 6358 in
series), computed here independently of the code, never from the code's output.
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from emulator.plant.flow import series_conductance
from emulator.plant.physical import PhysicalPlant
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.presets import load_preset
from emulator.plant.valves import (
    LAYOUTS,
    PWM_START,
    ArmatureTiming,
    ValveSetup,
    initial_armatures,
    schedule,
)

R = dataclasses.replace
PA = 101_325.0
PS = 700_000.0
PERIOD = 0.01


BASE = load_preset("ideal_valves_and_supply")
"""The plant before its valve and supply mechanisms (docs/plant.md, "Presets"): each test here switches on
only what it tests, whatever the default plant (the paper fit's, every mechanism on) holds."""


def params(**sections: dict) -> PhysicalParams:
    base = BASE
    return R(base, **{name: R(getattr(base, name), **fields) for name, fields in sections.items()})


def setup(timing: ArmatureTiming, period: float = PERIOD, layout: str = "3/2") -> ValveSetup:
    return ValveSetup(LAYOUTS[layout], (timing, timing), (0.0, 0.0, 0.0, 0.0), period, 0.01, 0.001)


def open_time(duty: int, timing: ArmatureTiming, samples: int = 3, period: float = PERIOD) -> float:
    """Integral of chamber 1's supply weight over the last of ``samples`` samples at ``duty`` (s)."""
    s = setup(timing, period)
    pwm, arm = PWM_START, initial_armatures(s.layout)
    total = 0.0
    for _ in range(samples):
        steps, pwm, arm = schedule(duty, pwm, arm, s)
        total = sum(n * h * w1 for n, h, w1, *_ in steps)
    return total


def pulse(duty: int, period: float = PERIOD) -> float:
    return duty / 255 * period


@pytest.mark.parametrize("duty", [45, 60, 80, 120, 200])
def test_a_delay_valve_is_open_from_the_opening_delay_to_the_closing_delay_after_the_pulse(duty: int) -> None:
    t_on, t_off = 0.0016, 0.001
    timing = ArmatureTiming(t_on, 0.0, t_off, 0.0)
    expected = min(PERIOD, pulse(duty) - t_on + t_off)
    assert open_time(duty, timing) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("duty", [48, 55, 65, 80, 110, 160])
def test_an_armature_opens_partly_on_a_pulse_shorter_than_its_opening_time(duty: int) -> None:
    t_d, t_o, t_doff, t_c = 0.0015, 0.004, 0.001, 0.002
    timing = ArmatureTiming(t_d, t_o, t_doff, t_c)
    rising = pulse(duty) + t_doff - t_d  # from the start of the travel until it turns back
    peak = min(1.0, rising / t_o)
    # lift against time: up at 1/t_o, held at 1 once open, down at 1/t_close: the area under it
    up_area = peak * peak * t_o / 2.0
    held = max(0.0, rising - t_o)
    down_area = peak * peak * t_c / 2.0
    assert open_time(duty, timing) == pytest.approx(up_area + held + down_area, rel=1e-9)


def test_the_flow_against_duty_comes_from_the_armature() -> None:
    slow = ArmatureTiming(0.0015, 0.005, 0.001, 0.002)
    fast = ArmatureTiming(0.0015, 0.0, 0.001, 0.0)
    # just above the threshold the slow armature barely lifts; at full duty both are open all the time
    assert open_time(50, slow) < 0.25 * open_time(50, fast)
    assert open_time(255, slow) == pytest.approx(open_time(255, fast)) == pytest.approx(PERIOD)


@pytest.mark.parametrize("period", [0.004, 0.02, 0.0075])
def test_a_carrier_period_that_does_not_divide_the_sample_keeps_the_mean_duty(period: float) -> None:
    # ideal valves: the open time over many samples is the duty's share of them, whatever the period
    timing = ArmatureTiming(0.0, 0.0, 0.0, 0.0)
    s = setup(timing, period)
    pwm, arm = PWM_START, initial_armatures(s.layout)
    total = 0.0
    samples = 120  # 1.2 s: a whole number of every period above
    for _ in range(samples):
        steps, pwm, arm = schedule(100, pwm, arm, s)
        total += sum(n * h * w1 for n, h, w1, *_ in steps)
    assert total / (samples * 0.01) == pytest.approx(100 / 255, rel=1e-6)


def test_the_duty_is_latched_at_the_start_of_each_carrier_period() -> None:
    # a 20 ms carrier spans two samples: the second sample's duty takes effect only at the next period
    timing = ArmatureTiming(0.0, 0.0, 0.0, 0.0)
    s = setup(timing, 0.02)
    pwm, arm = PWM_START, initial_armatures(s.layout)
    steps, pwm, arm = schedule(255, pwm, arm, s)  # the period's pulse is 20 ms: high all along
    steps, pwm, arm = schedule(0, pwm, arm, s)  # still within the first period: stays high
    assert sum(n * h * w1 for n, h, w1, *_ in steps) == pytest.approx(0.01)
    steps, pwm, arm = schedule(0, pwm, arm, s)  # a new period latches 0
    assert sum(n * h * w1 for n, h, w1, *_ in steps) == pytest.approx(0.0)


def _rest(layout: str, ticks: int = 200) -> PhysicalPlant:
    p = params(
        valves={"layout": layout},
        air={"supply_pa": PS},
        leakage={"piston_kg_s_pa": 0.0, "rod_seal_kg_s_pa": 0.0},
        initial={"position_mm": 100.0, "pressure_1_pa": 4e5, "pressure_2_pa": 3e5, "clamped": True},
    )
    plant = PhysicalPlant(p)
    for _ in range(ticks):
        plant.step(0)
    return plant


def test_the_valve_arrangement_decides_what_the_chambers_do_at_rest() -> None:
    vented = _rest("3/2").pressures_pa
    assert vented == pytest.approx((PA, PA), rel=1e-3)
    for layout in ("closed_centre", "2/2"):
        assert _rest(layout).pressures_pa == pytest.approx((4e5, 3e5), rel=1e-9)
    assert _rest("pressure_centre").pressures_pa == pytest.approx((PS, PS), rel=1e-3)


@pytest.mark.parametrize("layout", ["3/2", "closed_centre", "pressure_centre", "2/2"])
def test_at_full_duty_every_arrangement_fills_one_chamber_and_exhausts_the_other(layout: str) -> None:
    fast = {"c_exhaust_1_dm3_s_bar": 0.2, "c_exhaust_2_dm3_s_bar": 0.2}
    p = params(valves={"layout": layout, **fast}, air={"supply_pa": PS}, initial={"clamped": True})
    plant = PhysicalPlant(p)
    for _ in range(150):
        plant.step(255)
    p1, p2 = plant.pressures_pa
    assert p1 == pytest.approx(PS, rel=2e-3) and p2 == pytest.approx(PA, rel=2e-3)
    for _ in range(150):
        plant.step(-255)
    p1, p2 = plant.pressures_pa
    assert p1 == pytest.approx(PA, rel=2e-3) and p2 == pytest.approx(PS, rel=2e-3)


def test_a_line_volume_shares_its_air_with_the_chamber_it_feeds() -> None:
    # a line whose restriction barely passes anything: opening the valve equalises line and chamber as
    # Boyle says (isothermal), P = (Ps V_L + Pa V_c) / (V_L + V_c)
    p = params(
        valves={"layout": "closed_centre", "c_supply_1_dm3_s_bar": 0.3},
        supply={"line_conductance_1_dm3_s_bar": 1e-6, "line_volume_1_cm3": 10.0},
        air={"supply_pa": PS},
        leakage={"piston_kg_s_pa": 0.0, "rod_seal_kg_s_pa": 0.0},
        initial={"position_mm": 50.0, "clamped": True},
    )
    plant = PhysicalPlant(p)
    v_line, v_chamber = 10e-6, plant.volumes_m3[0]
    total = plant.line_masses_kg[0] + plant.air_masses_kg[0]
    for _ in range(30):
        plant.step(255)
    expected = (PS * v_line + PA * v_chamber) / (v_line + v_chamber)
    assert plant.pressures_pa[0] == pytest.approx(expected, rel=0.01)
    assert plant.line_pressures_pa[0] == pytest.approx(expected, rel=0.01)
    assert plant.line_masses_kg[0] + plant.air_masses_kg[0] == pytest.approx(total, rel=1e-3)


def test_the_supply_sags_while_a_chamber_fills_and_recovers_after() -> None:
    p = params(
        supply={"line_conductance_1_dm3_s_bar": 0.03, "line_volume_1_cm3": 5.0},
        air={"supply_pa": PS},
        initial={"position_mm": 100.0, "clamped": True},
    )
    plant = PhysicalPlant(p)
    lowest = PS
    for _ in range(20):
        plant.step(255)
        lowest = min(lowest, plant.line_pressures_pa[0])
    assert lowest < 0.8 * PS  # the line drains faster than its restriction refills it
    for _ in range(300):
        plant.step(255)  # the chamber full, the line refills to the supply
    assert plant.line_pressures_pa[0] == pytest.approx(PS, rel=2e-3)
    assert plant.pressures_pa[0] == pytest.approx(PS, rel=3e-3)


def test_the_line_and_chamber_step_neither_rings_nor_overshoots_when_stiff() -> None:
    # a tiny line volume behind a large valve: a stiff pair; the pressures must approach monotonically
    p = params(
        valves={"c_supply_1_dm3_s_bar": 0.5},
        supply={"line_conductance_1_dm3_s_bar": 0.5, "line_volume_1_cm3": 0.05},
        air={"supply_pa": PS},
        leakage={"piston_kg_s_pa": 0.0, "rod_seal_kg_s_pa": 0.0},
        initial={"position_mm": 5.0, "clamped": True},
    )
    plant = PhysicalPlant(p)
    previous = plant.pressures_pa[0]
    for _ in range(100):
        plant.step(255)
        p1 = plant.pressures_pa[0]
        assert previous - 1.0 <= p1 <= PS * (1 + 1e-9)
        assert plant.line_pressures_pa[0] <= PS * (1 + 1e-9)
        previous = p1


def test_two_equal_elements_in_series_pass_four_fifths_of_one() -> None:
    # b = 0.5 each: the downstream element chokes at x Pu with phi(x) = x, 1 - (2x - 1)^2 = x^2, x = 0.8;
    # small-flow drops add: (1 - b) / C^2 = 2 (0.5) / C1^2, b = 1 - 0.64 = 0.36
    c, b = series_conductance(0.1, 0.5, 0.1, 0.5)
    assert c == pytest.approx(0.08, rel=1e-9)
    assert b == pytest.approx(0.36, rel=1e-9)
    assert series_conductance(0.0, 0.5, 0.1, 0.3) == (0.1, 0.3)


def test_a_port_restriction_slows_both_the_fill_and_the_exhaust() -> None:
    def time_to(target: float, duty: int, restricted: bool) -> int:
        supply = {"port_conductance_1_dm3_s_bar": 0.02} if restricted else {}
        p = params(supply=supply, air={"supply_pa": PS}, initial={"position_mm": 100.0, "clamped": True})
        plant = PhysicalPlant(p)
        if duty < 0:
            for _ in range(300):
                plant.step(255)
        for k in range(1, 2000):
            plant.step(duty)
            p1 = plant.pressures_pa[0]
            if (duty > 0 and p1 >= target) or (duty < 0 and p1 <= target):
                return k
        return 2000

    assert time_to(5e5, 255, True) > 2 * time_to(5e5, 255, False)
    assert time_to(2e5, -255, True) > 1.2 * time_to(2e5, -255, False)


def test_the_ideal_preset_switches_every_mechanism_off() -> None:
    from emulator.plant.presets import load_preset

    preset = load_preset("ideal_valves_and_supply")
    v, s = preset.valves, preset.supply
    assert (v.opening_time_1_s, v.opening_time_2_s, v.closing_time_1_s, v.closing_time_2_s) == (0, 0, 0, 0)
    assert v.layout == "3/2"
    for chamber in (1, 2):
        assert s.line_volume_cm3(chamber) == s.line_conductance(chamber) == s.port_conductance(chamber) == 0.0
    assert math.isclose(preset.friction.static_n, 2.5) and math.isclose(preset.friction.viscous_n_s_m, 90.0)


def test_a_valve_slower_than_its_carrier_never_opens_fully_at_partial_duty() -> None:
    # 8 ms to open at a 5 ms carrier: each pulse lifts it part way, each pause lets it fall back
    timing = ArmatureTiming(0.001, 0.008, 0.0005, 0.004)
    s = setup(timing, period=0.005)
    pwm, arm = PWM_START, initial_armatures(s.layout)
    lifts = []
    for _ in range(50):
        _, pwm, arm = schedule(180, pwm, arm, s)
        lifts.append(arm[0].lift)
    assert max(lifts) < 1.0
    assert lifts[-1] == pytest.approx(lifts[-2], abs=1e-9)  # a periodic steady state
    # the same valve at full duty opens fully and stays open
    pwm, arm = PWM_START, initial_armatures(s.layout)
    for _ in range(5):
        _, pwm, arm = schedule(255, pwm, arm, s)
    assert arm[0].lift == 1.0
