"""The C plant (``--plant-impl c``, emulator/cplant) against the Python reference (emulator/plant/
physical.py): the same command sequences, fixture calls and sensor noise through both, sample by sample.

The contract: positions within one encoder count (0.01 mm) and forces within one ADC count for at least
99.9 % of samples, on the default plant, on every mechanism switched on (valve armature travel, supply lines
with their volume, port restrictions, a polytropic exponent, a hanging payload, sensor noise, a carrier that
does not divide Ts) under each valve arrangement and the averaged valve mode, and on each shipped preset."""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable

import pytest

from emulator.cplant import make_plant_impl
from emulator.cplant.plant import CPhysicalPlant, UnsupportedPlant
from emulator.plant import load_params
from emulator.plant.friction import FRICTION_MODELS, StribeckFriction
from emulator.plant.physical import PhysicalPlant
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.presets import preset_names, preset_path
from protocol.constants import PWM_MAX

SHARE = 0.999
"""The share of samples that must agree within one count (position) and one ADC count (force)."""
TICKS = 3000
AVERAGED_TICKS = 1200
"""The averaged valve mode schedules each new duty on a fine grid (in Python, both plants): fewer ticks."""
CENTRE_MM = 100.0


def all_mechanisms(base: PhysicalParams, **valves: object) -> PhysicalParams:
    """``base`` with every mechanism the default leaves off switched on (module docstring)."""
    return dataclasses.replace(
        base,
        valves=dataclasses.replace(
            base.valves,
            opening_time_1_s=0.003,
            opening_time_2_s=0.002,
            closing_time_1_s=0.002,
            closing_time_2_s=0.0025,
            pwm_period_s=0.007,
            **valves,
        ),
        supply=dataclasses.replace(
            base.supply,
            line_conductance_1_dm3_s_bar=0.1,
            line_conductance_2_dm3_s_bar=0.12,
            line_volume_1_cm3=5.0,
            line_volume_2_cm3=3.0,
            port_conductance_1_dm3_s_bar=0.3,
            port_conductance_2_dm3_s_bar=0.25,
        ),
        air=dataclasses.replace(base.air, polytropic_exponent=1.2),
        mechanics=dataclasses.replace(base.mechanics, mounting="vertical", payload_kg=3.0),
        sensors=dataclasses.replace(base.sensors, position_noise_counts=0.7, force_noise_n=0.3),
    )


CASES: dict[str, Callable[[], PhysicalParams]] = {
    "default": PhysicalParams,
    "all mechanisms, 3/2": lambda: all_mechanisms(PhysicalParams()),
    **{
        f"all mechanisms, {layout}": (lambda layout=layout: all_mechanisms(PhysicalParams(), layout=layout))
        for layout in ("closed_centre", "pressure_centre", "2/2")
    },
    "all mechanisms, averaged valves": lambda: all_mechanisms(PhysicalParams(), mode="averaged"),
    **{f"preset {name}": (lambda name=name: load_params(preset_path(name))) for name in preset_names()},
}


class Drive:
    """The command of each tick: seeded PRBS about a level, steps, and random duties, steered about
    mid-stroke by the rod's own position so that the run stays off the stops most of the time."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        self.level = 0

    def command(self, k: int, position_mm: float) -> int:
        phase = (k // 500) % 3
        steer = round(2.0 * (CENTRE_MM - position_mm))
        if phase == 0:  # PRBS of +-40 counts about a steered level, clocked every 4 ticks
            if k % 4 == 0:
                self.level = self.rng.choice((-40, 40))
            u = steer + self.level
        elif phase == 1:  # steps between fixed duties
            if k % 60 == 0:
                self.level = self.rng.choice((-255, -120, -62, 0, 45, 62, 100, 255))
            u = self.level
        else:  # anything
            u = self.rng.randint(-PWM_MAX, PWM_MAX)
        return max(-PWM_MAX, min(PWM_MAX, u))


def fixture_call(k: int, plant: PhysicalPlant) -> None:
    """What the fixture does during a campaign: clamp and release, a payload, a supply change, a reset."""
    if k == 900:
        plant.set_clamped(True)
    elif k == 1200:
        plant.set_clamped(False)
        plant.set_payload_kg(1.5)
    elif k == 1800:
        plant.set_supply_pa(500_000.0)
    elif k == 2400:
        plant.reset()


@pytest.mark.parametrize("case", list(CASES))
def test_the_c_plant_gives_the_python_plants_samples(case: str) -> None:
    params = CASES[case]()
    reference, c_plant = PhysicalPlant(params, seed=11), CPhysicalPlant(params, seed=11)
    drive = Drive(seed=5)
    ticks = AVERAGED_TICKS if params.valves.mode == "averaged" else TICKS
    position_ok = force_ok = 0
    worst_counts = worst_adc = 0
    moved = 0.0
    for k in range(ticks):
        fixture_call(k, reference)
        fixture_call(k, c_plant)
        u = drive.command(k, reference.position_mm)
        start = reference.position_mm
        reference.step(u)
        c_plant.step(u)
        moved += abs(reference.position_mm - start)
        dp = abs(reference.position_counts - c_plant.position_counts)
        df = abs(reference.force_count - c_plant.force_count)
        position_ok += dp <= 1
        force_ok += df <= 1
        worst_counts, worst_adc = max(worst_counts, dp), max(worst_adc, df)
    report = f"{case}: worst {worst_counts} counts, {worst_adc} ADC counts over {ticks} samples"
    assert moved > 200.0, f"the drive hardly moved the rod ({moved:.0f} mm): {report}"
    assert position_ok / ticks >= SHARE, report
    assert force_ok / ticks >= SHARE, report


def test_the_c_plant_keeps_the_python_plants_state_and_fixture() -> None:
    """The state the interface shows (truth, pressures, lines, valves, stuck, payload) after a run."""
    params = all_mechanisms(PhysicalParams())
    reference, c_plant = PhysicalPlant(params, seed=2), make_plant_impl("nonlinear", params, 2, "c")
    assert isinstance(c_plant, CPhysicalPlant)
    for k in range(400):
        u = 255 if (k // 40) % 2 else -200
        reference.step(u)
        c_plant.step(u)
    for name in ("position_mm", "velocity_mm_s", "force_n", "pressures_pa", "line_pressures_pa",
                 "air_masses_kg", "valve_lifts", "stuck", "payload_kg", "supply_pa", "time_s"):  # fmt: skip
        assert getattr(c_plant, name) == pytest.approx(getattr(reference, name), rel=1e-9, abs=1e-12), name


def test_a_friction_model_the_c_plant_lacks_is_refused_naming_it() -> None:
    class Sticky(StribeckFriction):
        name = "sticky_test"

    FRICTION_MODELS[Sticky.name] = Sticky
    try:
        params = dataclasses.replace(
            PhysicalParams(), friction=dataclasses.replace(PhysicalParams().friction, model="sticky_test")
        )
        with pytest.raises(UnsupportedPlant, match="no friction model 'sticky_test'"):
            CPhysicalPlant(params)
        with pytest.raises(ValueError, match="no friction model 'sticky_test'"):
            make_plant_impl("nonlinear", params, 0, "c")
        assert isinstance(make_plant_impl("nonlinear", params, 0, "python"), PhysicalPlant)
    finally:
        del FRICTION_MODELS[Sticky.name]
