"""Parameters of the physical (nonlinear) double-acting cylinder, with units and sources.

Every default is the calibrated set described in ``docs/plant.md`` (its parameter table gives each
value's physical range and source; ``scripts/calibrate_plant.py`` measures what the set reaches against
eq 6 and 7). Sections map to TOML tables of the same names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

from emulator.plant import validation as v
from emulator.plant.base import MOUNTING_NAMES
from emulator.plant.flow import ATMOSPHERE_PA, T_REF_K
from emulator.plant.friction import FrictionParams
from emulator.plant.sensors import SensorParams
from protocol.constants import PWM_MAX, TICK_PERIOD_S

__all__ = [
    "AirParams",
    "CylinderParams",
    "FrictionParams",
    "InitialParams",
    "IntegratorParams",
    "LeakageParams",
    "MechanicsParams",
    "PhysicalParams",
    "SensorParams",
    "SupplyParams",
    "ValveParams",
]

GRAVITY_M_S2: float = 9.81
"""Standard gravity; Table 3's theory uses 9.81 m/s^2 (docs/paper.md, Compliance), not the text's 9.8."""

PRESSURE_FLOOR_FRACTION: float = 0.05
"""Chamber pressures are kept >= this fraction of atmosphere: a safety net of the integrator (its scheme
keeps them positive), and the lowest initial pressure a parameter file may give."""

PRESSURE_CEILING_FACTOR: float = 4.0
"""Chamber pressures are kept <= this multiple of the supply: a safety net far above any physical state
(a moving rod can compress the rod chamber above the supply by at most the area ratio A1/A2 for the loads
the actuator itself produces)."""

MAX_VALVE_TIME_S: float = 0.1
"""The longest armature delay or travel time accepted (a valve may take longer than a PWM period to open:
it then never opens fully at that carrier, which the armature model follows across periods)."""

MIN_PWM_PERIOD_S: float = 0.0005
MAX_PWM_PERIOD_S: float = 0.1
"""The PWM carrier periods accepted: 10 kHz down to 10 Hz."""

FORCE_SENSOR_LAG_S = 0.005
"""The force sensor path's lag: a pressure transducer responds in about 1 ms, the delta-sigma ADC's
decimation filter adds a few ms (docs/plant.md: at most 10 ms). Eq 7's slow pole is the chamber's own."""

VALVE_LAYOUTS = ("3/2", "closed_centre", "pressure_centre", "2/2", "5/3")
"""What the valves do at rest (emulator/plant/valves.py): '3/2' two 3/2 valves that vent both chambers at
PWM 0; 'closed_centre' a 5/3 closed-centre valve (PWM 0 holds the air in both; '5/3' is its older name);
'pressure_centre' a 5/3 pressure-centre valve (PWM 0 puts both on the supply); '2/2' four 2/2 valves, a fill
and an exhaust valve per chamber, that hold at rest."""

VALVE_MODES = ("switched", "averaged")
"""'switched': the exact lift of each armature within the sample (the reference); 'averaged': each path's
mean weight over the sample applied continuously."""

MOUNTINGS = tuple(MOUNTING_NAMES)
"""The accepted ``mechanics.mounting`` values (:class:`emulator.plant.base.Mounting` by name): 'vertical'
hangs the cylinder rod down, so gravity pulls the rod out (+x), as with the paper's hanging mass of
Table 3 (deflection m g / ks); 'vertical_rod_up': gravity pushes the rod in (-x); 'horizontal': none."""


@dataclass(frozen=True)
class CylinderParams:
    """Geometry of the double-acting single-rod cylinder. Chamber 1 is the cap side (extends the rod)."""

    bore_mm: float = 16.0
    """Piston diameter: (Ps - Pa) A1 = 120.4 N at 7 bar absolute."""
    rod_mm: float = 6.0
    """Rod diameter; A2 = A1 - Ar is the rod-side piston area."""
    stroke_mm: float = 200.0
    """Stroke (paper, section 2); end stops at 0 and at the stroke."""
    dead_volume_1_cm3: float = 1.2
    """Cap-side dead volume at x = 0: end-cap cushion space, port and the speed controller on it (range
    0.5-3 cm^3, docs/plant.md)."""
    dead_volume_2_cm3: float = 0.8
    """Rod-side dead volume at full stroke: the rod-end port and the valve mounted on it."""

    def __post_init__(self) -> None:
        v.positive("cylinder.bore_mm", self.bore_mm)
        v.positive("cylinder.rod_mm", self.rod_mm)
        if self.rod_mm >= self.bore_mm:
            raise v.InvalidParameterError(
                "cylinder.rod_mm", f"must be < bore_mm {self.bore_mm}, got {self.rod_mm}"
            )
        v.positive("cylinder.stroke_mm", self.stroke_mm)
        v.positive("cylinder.dead_volume_1_cm3", self.dead_volume_1_cm3)
        v.positive("cylinder.dead_volume_2_cm3", self.dead_volume_2_cm3)


@dataclass(frozen=True)
class AirParams:
    """Supply, atmosphere and the thermodynamics of the chambers."""

    supply_pa: float = 700_000.0
    """Absolute supply pressure: 6 bar gauge shop air."""
    atmosphere_pa: float = ATMOSPHERE_PA
    """Absolute ambient / exhaust pressure."""
    temperature_k: float = T_REF_K
    """Air temperature of the supply and of the flows (the flow equations use it for sqrt(T0/T))."""
    polytropic_exponent: float = 1.0
    """n of the chamber gas law P = Pa (rho / rho_a)^n. 1 (isothermal, the default) keeps the gas law,
    the ISO 6358 flows (taken at ``temperature_k``) and the mass balance consistent; Richer & Hurmuzlu
    (2000) use 1.2 (the flows then still use ``temperature_k``, a simplification)."""

    def __post_init__(self) -> None:
        v.positive("air.atmosphere_pa", self.atmosphere_pa)
        v.finite("air.supply_pa", self.supply_pa)
        if self.supply_pa <= self.atmosphere_pa:
            raise v.InvalidParameterError(
                "air.supply_pa", f"must exceed atmosphere_pa {self.atmosphere_pa}, got {self.supply_pa}"
            )
        v.positive("air.temperature_k", self.temperature_k)
        v.in_range("air.polytropic_exponent", self.polytropic_exponent, 1.0, 1.4)


@dataclass(frozen=True)
class ValveParams:
    """The on/off valves: arrangement, PWM carrier, armature timing and ISO 6358 flow, per chamber.

    Chamber i's valve (the solenoid of +PWM for chamber 1, of -PWM for chamber 2, or in the '2/2'
    arrangement both valves of chamber i) has its own four armature times (emulator/plant/valves.py) and
    its own supply and exhaust conductances.
    """

    ALIASES: ClassVar[dict[str, tuple[str, ...]]] = {
        "opening_delay_s": ("opening_delay_1_s", "opening_delay_2_s"),
        "closing_delay_s": ("closing_delay_1_s", "closing_delay_2_s"),
    }
    """Keys of earlier parameter files that set both chambers' field at once."""

    layout: str = "3/2"
    """See VALVE_LAYOUTS; +PWM pulses solenoid 1 (chamber 1 to supply), -PWM solenoid 2 (chamber 2)."""
    mode: str = "switched"
    """See VALVE_MODES."""
    pwm_period_s: float = 0.01
    """The PWM carrier period; the duty is latched at each period's start (it need not divide Ts)."""
    opening_delay_1_s: float = 0.0016
    """Chamber 1's valve: from the command's rise until the armature starts to open (the coil current
    reaching the pull-in force); a pulse of at most this never opens the valve: the opening threshold is
    255 t_d,on / T_pwm counts."""
    opening_delay_2_s: float = 0.0016
    """Chamber 2's valve, as ``opening_delay_1_s``."""
    opening_time_1_s: float = 0.0
    """Chamber 1's valve: the armature's travel from closed to open (0: at once)."""
    opening_time_2_s: float = 0.0
    """Chamber 2's valve, as ``opening_time_1_s``."""
    closing_delay_1_s: float = 0.001
    """Chamber 1's valve: from the command's fall until the armature starts to close (the current decaying
    to the drop-out force)."""
    closing_delay_2_s: float = 0.001
    """Chamber 2's valve, as ``closing_delay_1_s``."""
    closing_time_1_s: float = 0.0
    """Chamber 1's valve: the armature's travel from open to closed (0: at once)."""
    closing_time_2_s: float = 0.0
    """Chamber 2's valve, as ``closing_time_1_s``."""
    c_supply_1_dm3_s_bar: float = 0.077
    """Sonic conductance C of chamber 1's supply path: the valve and the free-flow (check-valve) path of
    the miniature speed controller on the cap port, in series. With the exhaust it sets eq 7's force gain
    (1.6 N per count near PWM 65: the chamber fills about 2.7 times as fast as it exhausts)."""
    c_exhaust_1_dm3_s_bar: float = 0.0285
    """Sonic conductance C of chamber 1's exhaust path: the speed controller's metering needle (meter-out),
    set so the rod retracts at about 140-150 mm/s (the choked exhaust's volume flow over A1)."""
    c_supply_2_dm3_s_bar: float = 0.35
    """Sonic conductance C of chamber 2's supply path: a fast 3/2 valve of the 100 l/min class on the
    rod-end port. Fills the rod chamber fast enough to catch a hanging mass (Table 3)."""
    c_exhaust_2_dm3_s_bar: float = 0.0265
    """Sonic conductance C of chamber 2's exhaust path: the meter-out needle that sets the extension speed
    (about 155 mm/s: the choked exhaust's volume flow over A2)."""
    critical_ratio: float = 0.44
    """b of ISO 6358: flow is choked for Pd/Pu <= b."""
    laminar_ratio: float = 0.995
    """b_lam: above this pressure ratio the flow is linear (laminar) in the pressure difference."""

    def __post_init__(self) -> None:
        v.one_of("valves.layout", self.layout, VALVE_LAYOUTS)
        v.one_of("valves.mode", self.mode, VALVE_MODES)
        v.in_range("valves.pwm_period_s", self.pwm_period_s, MIN_PWM_PERIOD_S, MAX_PWM_PERIOD_S)
        for chamber in (1, 2):
            for name in ("opening_delay", "opening_time", "closing_delay", "closing_time"):
                key = f"{name}_{chamber}_s"
                v.in_range(f"valves.{key}", getattr(self, key), 0.0, MAX_VALVE_TIME_S)
        for name in ("c_supply_1", "c_exhaust_1", "c_supply_2", "c_exhaust_2"):
            v.positive(f"valves.{name}_dm3_s_bar", getattr(self, f"{name}_dm3_s_bar"))
        v.in_range("valves.critical_ratio", self.critical_ratio, 0.0, 0.99)
        v.in_range("valves.laminar_ratio", self.laminar_ratio, self.critical_ratio, 0.9999, low_open=True)

    def _both(self, name: str) -> float:
        first, second = getattr(self, f"{name}_1_s"), getattr(self, f"{name}_2_s")
        if first != second:
            raise ValueError(f"valves.{name}_1_s {first} and _2_s {second} differ: ask for one chamber's")
        return float(first)

    @property
    def opening_delay_s(self) -> float:
        """Both valves' opening delay, where they agree (ValueError when the chambers' differ)."""
        return self._both("opening_delay")

    @property
    def closing_delay_s(self) -> float:
        """Both valves' closing delay, where they agree (ValueError when the chambers' differ)."""
        return self._both("closing_delay")

    def opening_threshold_pwm(self, chamber: int) -> float:
        """The duty below which chamber ``chamber``'s valve never opens: 255 t_d,on / T_pwm counts (a pulse
        no longer than the opening delay never moves the armature)."""
        return PWM_MAX * getattr(self, f"opening_delay_{chamber}_s") / self.pwm_period_s


@dataclass(frozen=True)
class SupplyParams:
    """The supply path and the restrictions between valve and chamber, per chamber (0 switches one off).

    The regulator holds ``air.supply_pa`` at its outlet (an ideal source: the regulator's own restriction is
    lumped into each branch's line restriction). Chamber i's branch: the line restriction, then the line
    volume (the tube and the valve's inlet, a state: its pressure sags while the chamber fills), then the
    valve's supply path into the chamber. Between the valve and the chamber, both the supply and the exhaust
    flow pass the port restriction (a fitting or a narrow port), beside the chamber's dead volume.
    """

    line_conductance_1_dm3_s_bar: float = 0.0
    """Sonic conductance of the regulator and chamber 1's supply line (0: no restriction)."""
    line_conductance_2_dm3_s_bar: float = 0.0
    """Chamber 2's, as ``line_conductance_1_dm3_s_bar``."""
    line_volume_1_cm3: float = 0.0
    """Volume of chamber 1's supply line between its restriction and the valve (0: none, no state)."""
    line_volume_2_cm3: float = 0.0
    """Chamber 2's, as ``line_volume_1_cm3``."""
    port_conductance_1_dm3_s_bar: float = 0.0
    """Sonic conductance of the restriction between valve and chamber 1 (0: none)."""
    port_conductance_2_dm3_s_bar: float = 0.0
    """Chamber 2's, as ``port_conductance_1_dm3_s_bar``."""
    critical_ratio: float = 0.45
    """b of the line and port restrictions (ISO 6358; tubes and fittings: 0.4-0.5)."""

    def __post_init__(self) -> None:
        for chamber in (1, 2):
            v.non_negative(f"supply.line_conductance_{chamber}_dm3_s_bar", self.line_conductance(chamber))
            v.non_negative(f"supply.line_volume_{chamber}_cm3", self.line_volume_cm3(chamber))
            v.non_negative(f"supply.port_conductance_{chamber}_dm3_s_bar", self.port_conductance(chamber))
            if self.line_volume_cm3(chamber) > 0.0 and self.line_conductance(chamber) == 0.0:
                raise v.InvalidParameterError(
                    f"supply.line_conductance_{chamber}_dm3_s_bar",
                    "must be > 0 when the line has a volume (an ideal source would hold it at the supply)",
                )
        v.in_range("supply.critical_ratio", self.critical_ratio, 0.0, 0.99)

    def line_conductance(self, chamber: int) -> float:
        return float(getattr(self, f"line_conductance_{chamber}_dm3_s_bar"))

    def line_volume_cm3(self, chamber: int) -> float:
        return float(getattr(self, f"line_volume_{chamber}_cm3"))

    def port_conductance(self, chamber: int) -> float:
        return float(getattr(self, f"port_conductance_{chamber}_dm3_s_bar"))


@dataclass(frozen=True)
class LeakageParams:
    """Laminar leakage conductances (mass flow = c * pressure difference)."""

    piston_kg_s_pa: float = 2e-12
    """Across the piston seal, chamber 1 <-> chamber 2 (about 50 mL/min at 5 bar)."""
    rod_seal_kg_s_pa: float = 0.5e-12
    """Past the rod seal, chamber 2 <-> atmosphere."""

    def __post_init__(self) -> None:
        v.non_negative("leakage.piston_kg_s_pa", self.piston_kg_s_pa)
        v.non_negative("leakage.rod_seal_kg_s_pa", self.rod_seal_kg_s_pa)


@dataclass(frozen=True)
class MechanicsParams:
    """Moving mass, payload and mounting (gravity along the rod axis when vertical)."""

    moving_mass_kg: float = 0.21
    """Piston, rod (6 mm x 250 mm steel: 55 g), rod-end fittings and the encoder slider."""
    payload_kg: float = 0.0
    """Initial payload on the rod (the paper hangs 3 kg for Table 3); changeable at run time."""
    mounting: str = "horizontal"
    """See MOUNTINGS."""
    gravity_m_s2: float = GRAVITY_M_S2
    """Gravity along the rod when vertical (see GRAVITY_M_S2)."""

    def __post_init__(self) -> None:
        v.positive("mechanics.moving_mass_kg", self.moving_mass_kg)
        v.non_negative("mechanics.payload_kg", self.payload_kg)
        v.one_of("mechanics.mounting", self.mounting, MOUNTINGS)
        v.non_negative("mechanics.gravity_m_s2", self.gravity_m_s2)


@dataclass(frozen=True)
class IntegratorParams:
    """Fixed-step integration."""

    sample_time_s: float = TICK_PERIOD_S
    """Ts: one ``step`` advances this long."""
    max_step_s: float = 0.001
    """Longest integration substep (segments between valve switching instants are split to fit)."""

    def __post_init__(self) -> None:
        v.positive("integrator.sample_time_s", self.sample_time_s)
        v.positive("integrator.max_step_s", self.max_step_s)
        if self.max_step_s > self.sample_time_s:
            raise v.InvalidParameterError(
                "integrator.max_step_s",
                f"must be <= sample_time_s {self.sample_time_s}, got {self.max_step_s}",
            )


@dataclass(frozen=True)
class InitialParams:
    """State at which the plant starts, at rest."""

    position_mm: float = 100.0
    """Rod position (0 = fully retracted)."""
    pressure_1_pa: float = ATMOSPHERE_PA
    """Absolute cap-side pressure (default: vented)."""
    pressure_2_pa: float = ATMOSPHERE_PA
    """Absolute rod-side pressure (default: vented)."""
    clamped: bool = False
    """Whether the fixture holds the rod from the start."""

    def __post_init__(self) -> None:
        v.finite("initial.position_mm", self.position_mm)
        v.positive("initial.pressure_1_pa", self.pressure_1_pa)
        v.positive("initial.pressure_2_pa", self.pressure_2_pa)


@dataclass(frozen=True)
class PhysicalParams:
    """All parameters of the physical plant (see the section classes for units and sources)."""

    KIND: ClassVar[str] = "nonlinear"
    cylinder: CylinderParams = field(default_factory=CylinderParams)
    air: AirParams = field(default_factory=AirParams)
    valves: ValveParams = field(default_factory=ValveParams)
    supply: SupplyParams = field(default_factory=SupplyParams)
    leakage: LeakageParams = field(default_factory=LeakageParams)
    friction: FrictionParams = field(default_factory=FrictionParams)
    mechanics: MechanicsParams = field(default_factory=MechanicsParams)
    sensors: SensorParams = field(default_factory=lambda: SensorParams(force_lag_s=FORCE_SENSOR_LAG_S))
    integrator: IntegratorParams = field(default_factory=IntegratorParams)
    initial: InitialParams = field(default_factory=InitialParams)

    def __post_init__(self) -> None:
        if not 0.0 <= self.initial.position_mm <= self.cylinder.stroke_mm:
            raise v.InvalidParameterError(
                "initial.position_mm",
                f"must be within the stroke 0..{self.cylinder.stroke_mm} mm, got {self.initial.position_mm}",
            )
        floor = PRESSURE_FLOOR_FRACTION * self.air.atmosphere_pa
        for name in ("pressure_1_pa", "pressure_2_pa"):
            value = getattr(self.initial, name)
            if not floor <= value <= self.air.supply_pa:
                raise v.InvalidParameterError(
                    f"initial.{name}",
                    f"must be within {floor}..{self.air.supply_pa} Pa (supply), got {value}",
                )

    @property
    def area_1_m2(self) -> float:
        """Cap-side piston area A1 = pi D^2 / 4."""
        return math.pi * (self.cylinder.bore_mm * 1e-3) ** 2 / 4.0

    @property
    def rod_area_m2(self) -> float:
        """Rod cross-section Ar = pi d^2 / 4."""
        return math.pi * (self.cylinder.rod_mm * 1e-3) ** 2 / 4.0

    @property
    def area_2_m2(self) -> float:
        """Rod-side piston area A2 = A1 - Ar."""
        return self.area_1_m2 - self.rod_area_m2

    @property
    def max_push_force_n(self) -> float:
        """Blocked force at full supply in chamber 1 and atmosphere in chamber 2: (Ps - Pa) A1."""
        return (self.air.supply_pa - self.air.atmosphere_pa) * self.area_1_m2

    @property
    def max_pull_force_n(self) -> float:
        """Blocked pull at full supply in chamber 2 and atmosphere in chamber 1: (Ps - Pa) A2."""
        return (self.air.supply_pa - self.air.atmosphere_pa) * self.area_2_m2
