"""The physical plant's equations as an ODE right-hand side, for general-purpose solvers.

Same equations as :mod:`emulator.plant.physical` (see there), with state y = [x (m), v (m/s), m1 (kg),
m2 (kg)] followed by the line masses mL1, mL2 of the chambers whose supply line has a volume, and the
valves as exact functions of time: :meth:`PlantOde.set_sample` gives the armatures' motion over one sample
(:func:`emulator.plant.valves.sample_motion`), and the right-hand side takes the path weights at ``t`` from
it. Stiction is Karnopp's stick band: for |v| < ``stick_band_m_s`` and |F + F_g| <= Fs the rod's
acceleration is -v / ``stick_relax_s`` (friction balances the force and damps the residual velocity). End
stops are not in the ODE (a solver needs events for them): use it where the rod stays off the stops, or
clamped (``clamped=True`` freezes x and v). It exists so that benchmarks can compare the fixed-step
integrator with ``scipy.integrate.solve_ivp`` on the same physics; the emulator does not use it.
"""

from __future__ import annotations

from emulator.plant.base import MOUNTING_NAMES, gravity_direction
from emulator.plant.flow import R_AIR_J_KG_K, flow_between, port_flow
from emulator.plant.friction import make_friction
from emulator.plant.paths import ChamberPaths
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.units import M3_PER_CM3, MM_PER_M
from emulator.plant.valves import Piece, weights_at


class PlantOde:
    """dy/dt of the physical plant (see the module docstring)."""

    def __init__(
        self,
        params: PhysicalParams,
        *,
        payload_kg: float | None = None,
        clamped: bool = False,
        stick_band_m_s: float = 1e-4,
        stick_relax_s: float = 1e-3,
    ) -> None:
        p = params
        self.a1, self.a2, self.ar = p.area_1_m2, p.area_2_m2, p.rod_area_m2
        self.stroke = p.cylinder.stroke_mm / MM_PER_M
        self.v01 = p.cylinder.dead_volume_1_cm3 * M3_PER_CM3
        self.v02 = p.cylinder.dead_volume_2_cm3 * M3_PER_CM3
        self.pa = p.air.atmosphere_pa
        self.ps = p.air.supply_pa
        self.rho_a = p.air.atmosphere_pa / (R_AIR_J_KG_K * p.air.temperature_k)
        self.n = p.air.polytropic_exponent
        paths = ChamberPaths(p)
        self.sup1, self.exh1, self.sup2, self.exh2 = paths.orifices
        self.line1, self.line2 = paths.lines
        self.vline1, self.vline2 = paths.line_volumes_m3
        self.valves = paths.valve_setup(p.integrator.sample_time_s, p.integrator.max_step_s)
        self.c_pis, self.c_rod = p.leakage.piston_kg_s_pa, p.leakage.rod_seal_kg_s_pa
        self.friction = make_friction(p.friction)
        payload = p.mechanics.payload_kg if payload_kg is None else payload_kg
        self.mass = p.mechanics.moving_mass_kg + payload
        direction = gravity_direction(MOUNTING_NAMES[p.mechanics.mounting])
        self.f_grav = self.mass * p.mechanics.gravity_m_s2 * direction
        self.clamped = clamped
        self.band = stick_band_m_s
        self.relax = stick_relax_s
        self.motions: list[list[Piece]] = []
        self.t_sample = 0.0
        self.weights = (0.0, 1.0, 0.0, 1.0)
        """The path weights used when no sample's motion is set (supply 1, exhaust 1, supply 2, exhaust 2)."""

    def set_sample(self, motions: list[list[Piece]], t_start: float) -> None:
        """The armatures' motion over the sample that starts at ``t_start`` (s)."""
        self.motions = motions
        self.t_sample = t_start

    def pressures(self, x: float, m1: float, m2: float) -> tuple[float, float]:
        """Chamber pressures (Pa) at position ``x`` (m) and masses ``m1``, ``m2`` (kg). A trial step of an
        explicit solver can take a nearly empty chamber's mass below zero; its pressure is then 0, not the
        NaN of a negative base to a fractional power (which no flow law can order)."""
        v1 = self.v01 + self.a1 * x
        v2 = self.v02 + self.a2 * (self.stroke - x)
        m1, m2 = max(m1, 0.0), max(m2, 0.0)
        return self.pa * (m1 / (self.rho_a * v1)) ** self.n, self.pa * (m2 / (self.rho_a * v2)) ** self.n

    def rhs(self, t: float, y: list[float]) -> list[float]:
        """dy/dt at ``t`` (module docstring)."""
        x, v, m1, m2 = y[0], y[1], y[2], y[3]
        p1, p2 = self.pressures(x, m1, m2)
        ws1, we1, ws2, we2 = (
            weights_at(self.valves, self.motions, t - self.t_sample) if self.motions else self.weights
        )
        leak = self.c_pis * (p1 - p2)
        dm1 = -leak
        dm2 = leak - self.c_rod * (p2 - self.pa)
        out_lines: list[float] = []
        k = 4
        for line, vline, ws, sup, pc, chamber in (
            (self.line1, self.vline1, ws1, self.sup1, p1, 1),
            (self.line2, self.vline2, ws2, self.sup2, p2, 2),
        ):
            q = 0.0
            if line is None:
                if ws:
                    q = ws * port_flow(self.ps, pc, sup)[0]
            else:
                pl = self.pa * max(y[k], 0.0) / (self.rho_a * vline)
                k += 1
                if ws:
                    q = ws * flow_between(pl, pc, sup)[0]
                out_lines.append(port_flow(self.ps, pl, line)[0] - q)
            if chamber == 1:
                dm1 += q
            else:
                dm2 += q
        if we1:
            dm1 += we1 * port_flow(self.pa, p1, self.exh1)[0]
        if we2:
            dm2 += we2 * port_flow(self.pa, p2, self.exh2)[0]
        if self.clamped:
            return [0.0, 0.0, dm1, dm2, *out_lines]
        f_net = p1 * self.a1 - p2 * self.a2 - self.pa * self.ar + self.f_grav
        friction = self.friction
        if abs(v) < self.band:
            if friction.sticks(f_net):  # Karnopp: friction holds the rod and damps the residual velocity
                return [v, -v / self.relax, dm1, dm2, *out_lines]
            # breaking away: the sliding friction at |v| acts against the net force
            slide = friction.sliding_n(abs(v))
            f_f = -slide if f_net > 0.0 else slide
            return [v, (f_net + f_f - friction.viscous_n_s_m * v) / self.mass, dm1, dm2, *out_lines]
        return [v, (f_net + friction.force_n(v, f_net)) / self.mass, dm1, dm2, *out_lines]
