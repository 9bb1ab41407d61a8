"""The physical range of every plant parameter a fit may move, with its source (docs/plant.md's table).

A range is what a real cylinder of this size, its valves and its lines can have, not what makes a figure
come out: the plant fit (``pneumo-bench fit-plant``) searches within these limits, and a parameter file
outside them is still accepted (the parameter classes check only what is physically possible at all).
``scale`` says how the range is searched: ``"log"`` for quantities known to an order of magnitude
(conductances, leakages), ``"linear"`` otherwise. A conductance range whose low end is 0 means "none" is
allowed there (no restriction, no line volume).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ParamRange:
    """One parameter's physical range (``name`` dotted as in a parameter file, e.g.
    ``valves.c_supply_1_dm3_s_bar``)."""

    name: str
    low: float
    high: float
    scale: str
    source: str


def _per_chamber(
    section: str, stem: str, unit: str, low: float, high: float, scale: str, source: str
) -> list[ParamRange]:
    return [ParamRange(f"{section}.{stem}_{c}_{unit}", low, high, scale, source) for c in (1, 2)]


VALVE_TIMES = (
    "small 3/2 solenoid valves switch in 2-10 ms (Festo MHA1/MH1, SMC S070, Bosch); low-cost ones longer"
)

PHYSICAL_RANGES: tuple[ParamRange, ...] = (
    *_per_chamber(
        "valves", "opening_delay", "s", 0.0005, 0.005, "linear", f"coil current to pull-in; {VALVE_TIMES}"
    ),
    *_per_chamber("valves", "opening_time", "s", 0.0, 0.008, "linear", f"armature travel; {VALVE_TIMES}"),
    *_per_chamber(
        "valves", "closing_delay", "s", 0.0002, 0.004, "linear", f"current decay to drop-out; {VALVE_TIMES}"
    ),
    *_per_chamber("valves", "closing_time", "s", 0.0, 0.008, "linear", f"armature return; {VALVE_TIMES}"),
    ParamRange("valves.pwm_period_s", 0.005, 0.02, "linear", "PSoC 8-bit PWM at 50-200 Hz (Ts = 10 ms)"),
    *_per_chamber(
        "valves",
        "c_supply",
        "dm3_s_bar",
        0.03,
        0.5,
        "log",
        "miniature 3/2 valves with fittings: C 0.03-0.4 (ISO 6358 data of 10-100 l/min valves)",
    ),
    *_per_chamber(
        "valves",
        "c_exhaust",
        "dm3_s_bar",
        0.01,
        0.2,
        "log",
        "a valve's exhaust, a silencer or a miniature speed controller's needle: C 0.01-0.2",
    ),
    ParamRange(
        "valves.critical_ratio", 0.2, 0.5, "linear", "ISO 6358 b of small valves (CKD, SMC catalogues)"
    ),
    *_per_chamber(
        "supply",
        "line_conductance",
        "dm3_s_bar",
        0.01,
        1.0,
        "log",
        "regulator and 2-4 mm tube of 0.3-3 m: C 0.01-1 (a shop-air drop with a small regulator)",
    ),
    *_per_chamber(
        "supply",
        "line_volume",
        "cm3",
        0.0,
        30.0,
        "linear",
        "0-3 m of 2.5-4 mm bore tube and the valve's inlet",
    ),
    *_per_chamber(
        "supply",
        "port_conductance",
        "dm3_s_bar",
        0.02,
        1.0,
        "log",
        "M5 ports, barbs and one-touch fittings of 3-4 mm tube: C 0.02-1",
    ),
    ParamRange("supply.critical_ratio", 0.3, 0.5, "linear", "tubes and fittings: b 0.3-0.5"),
    *_per_chamber(
        "cylinder",
        "dead_volume",
        "cm3",
        0.5,
        3.0,
        "linear",
        "end-cap cushion space and port of a 16 mm bore cylinder, with a fitting or valve on it",
    ),
    ParamRange("air.supply_pa", 500_000.0, 800_000.0, "linear", "shop air 4-7 bar gauge"),
    ParamRange(
        "air.polytropic_exponent",
        1.0,
        1.4,
        "linear",
        "isothermal to adiabatic (Richer & Hurmuzlu 2000: 1.2-1.4)",
    ),
    ParamRange(
        "friction.static_n",
        1.0,
        15.0,
        "linear",
        "breakaway of 16 mm bore seals: minimum operating pressure 0.05-0.07 MPa x 2 cm^2 = 1-15 N with "
        "the rod seal",
    ),
    ParamRange("friction.coulomb_n", 0.5, 12.0, "linear", "kinetic friction, at most the breakaway force"),
    ParamRange(
        "friction.stribeck_velocity_mm_s", 1.0, 20.0, "linear", "Stribeck velocity of pneumatic seals"
    ),
    ParamRange(
        "friction.viscous_n_s_m",
        0.0,
        150.0,
        "linear",
        "small-bore models: a few to some tens of N s/m (150 at most)",
    ),
    ParamRange(
        "mechanics.moving_mass_kg", 0.1, 0.3, "linear", "piston, 6 mm rod, rod-end fittings, encoder slider"
    ),
    ParamRange("sensors.force_lag_s", 0.0, 0.01, "linear", "pressure transducer (1 ms) and the ADC's filter"),
    ParamRange(
        "leakage.piston_kg_s_pa", 0.0, 1e-11, "linear", "piston seal: up to about 250 mL/min at 5 bar"
    ),
    ParamRange("leakage.rod_seal_kg_s_pa", 0.0, 5e-12, "linear", "rod seal: up to about 100 mL/min at 5 bar"),
)
"""Every parameter the plant fit may move, in the order of docs/plant.md's table."""

RANGES: dict[str, ParamRange] = {r.name: r for r in PHYSICAL_RANGES}
