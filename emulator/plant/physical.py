"""The physical plant: a double-acting single-rod cylinder driven by two on/off valves.

States: rod position x and velocity v, the air masses m1, m2 of the cap-side (1) and rod-side (2)
chambers, the air masses mL1, mL2 of the chambers' supply lines (only where a line has a volume); the
stuck flag of the friction model; the PWM generator's phase and each valve armature's lift (exact
functions of the commands, :mod:`emulator.plant.valves`). Equations (Richer & Hurmuzlu 2000, ISO 6358):

- volumes V1 = V01 + A1 x, V2 = V02 + A2 (L - x); pressures Pi = Pa (mi / (rho_a Vi))^n (polytropic);
  a line's pressure PLi = Pa mLi / (rho_a VLi) (isothermal: a thin tube exchanges its heat);
- dm1/dt = w_s1 q(PS1, P1) + w_e1 q(Pa, P1) - c_p (P1 - P2); dm2/dt = w_s2 q(PS2, P2) + w_e2 q(Pa, P2)
  + c_p (P1 - P2) - c_r (P2 - Pa), with q the ISO 6358 port flow (:mod:`emulator.plant.flow`), w the
  valve weights (:mod:`emulator.plant.valves`: armature lift, arrangement, series restriction) and PSi
  the supply the valve sees: the line pressure PLi, or the regulator's Ps where the line has no volume;
- dmLi/dt = q(Ps, PLi) - w_si q(PLi, Pi): the regulator refills the line through its restriction while
  the valve draws from it (the supply sags while a chamber fills);
- (M + m_payload) dv/dt = F - F_f(v) + F_g, F = P1 A1 - P2 A2 - Pa Ar (what the force sensor reads),
  F_f the friction model of :mod:`emulator.plant.friction` (default Stribeck + Coulomb + viscous), stuck
  while |F + F_g| <= its breakaway force; F_g = +/-(M + m_payload) g along the rod when vertical;
- inelastic end stops at 0 and L; a clamped rod has v = 0.

Integration (fixed step of at most ``integrator.max_step_s``, split at every instant a valve armature
starts or stops moving, its weights taken at each substep's midpoint): a leapfrog (drift half a step,
kick, drift half a step) for the mechanics, with the forces at mid-step, the viscous term implicit (the
theta-method below) and a projection onto v = 0 with a stuck state at each velocity zero crossing; for
each chamber's mass a
linearly implicit theta-method, m+ = m + h f / (1 + theta z), z = -h df/dm, whose theta goes from
1/2 (second order) when the flow is not stiff to 1 (L-stable) when it is, so the stiff laminar flow
at small volumes neither rings nor settles on a wrong pressure, and the mass stays positive; a chamber
with a line volume steps together with its line by the same method on their 2 x 2 Jacobian (the matrix
I - theta h J of a compartmental system is an M-matrix: no ringing, and the mass leaving the line is the
mass entering the chamber exactly); a step that would carry a chamber past the pressure of what it is
connected to is cut there. Masses rather
than pressures are the states, so the air mass is conserved exactly when no air flows; pressures
follow from masses and volumes. Error against a 100x smaller step: see ``docs/plant.md``
(``benchmarks/bench_plant.py`` measures it).
"""

from __future__ import annotations

import math
from math import exp

from emulator.plant.base import MOUNTING_NAMES, PlantBase, gravity_direction
from emulator.plant.flow import (
    R_AIR_J_KG_K,
    Orifice,
    flow_between,
    mass_kg,
    port_flow,
    pressure_pa,
)
from emulator.plant.friction import make_friction
from emulator.plant.paths import ChamberPaths
from emulator.plant.physical_params import PRESSURE_CEILING_FACTOR, PRESSURE_FLOOR_FRACTION, PhysicalParams
from emulator.plant.units import M3_PER_CM3, MM_PER_M
from emulator.plant.validation import InvalidParameterError
from emulator.plant.valves import PWM_START, Armature, Pwm, Substep, initial_armatures, schedule
from protocol.constants import PWM_MAX

_SCHEDULE_CACHE_LIMIT = 8192
LARGE_STEP = 0.1  # a mass step beyond this fraction of the chamber's air is checked against the bounds

Substeps = list[Substep]
"""One sample's substeps: (count, length in s, weights supply 1, exhaust 1, supply 2, exhaust 2)."""


def _limit_step(
    dm: float,
    m: float,
    p: float,
    n: float,
    to_supply: bool,
    to_exhaust: bool,
    ps: float,
    pa: float,
    p_other: float,
    leaks: bool,
) -> float:
    """Cap a chamber's mass step so its pressure does not cross the highest (filling) or lowest
    (emptying) pressure among what it is connected to: the exact solution approaches those monotonically.
    Only needed when one step moves a large fraction of the chamber's air (stiff flow at small volume).
    """
    sources = [q for q, on in ((ps, to_supply), (pa, to_exhaust), (p_other, leaks)) if on]
    if not sources:
        return dm
    p_new = p * (1.0 + dm / m) ** n
    if dm > 0.0:
        bound = max(sources)
        if p < bound < p_new:
            return m * ((bound / p) ** (1.0 / n) - 1.0)
    else:
        bound = min(sources)
        if p_new < bound < p:
            return m * ((bound / p) ** (1.0 / n) - 1.0)
    return dm


def _end_stop(x: float, stroke: float) -> tuple[float, float, bool]:
    """(x, v, stuck) of a rod that has reached an end stop (x <= 0 or x >= stroke): the stops are
    inelastic, so it rests there, held, until a net force beyond the breakaway pulls it off."""
    return (0.0 if x <= 0.0 else stroke), 0.0, True


def _line_step(
    h: float,
    ps: float,
    pl: float,
    ml: float,
    line: Orifice,
    ws: float,
    sup: Orifice,
    pc: float,
    mc: float,
    n: float,
    f_rest: float,
    j_rest: float,
) -> tuple[float, float]:
    """(dm_line, dm_chamber) of one step of a chamber and its supply line together: the regulator at ``ps``
    refills the line (pressure ``pl``, mass ``ml``, isothermal) through ``line``, the valve path ``sup`` at
    weight ``ws`` carries air from the line into the chamber (``pc``, ``mc``, exponent ``n``), whose other
    net inflow is ``f_rest`` with derivative ``j_rest`` = d f_rest / d pc.

    The exponential Euler step h phi1(h J) f of the pair linearised about the step's start, phi1(z) =
    (e^z - 1) / z: exact for a linear system, so the stiff mode decays without ringing and the slow one is
    followed to second order. J is compartmental (a Metzler matrix: off-diagonals >= 0), so its eigenvalues
    mu are real, and phi1(h J) comes from Sylvester's formula. The line-to-chamber flow enters both rows
    with opposite signs, so the step moves exactly as much air out of the line as into the chamber."""
    q_reg, j_reg = port_flow(ps, pl, line)
    q = da = db = 0.0
    if ws:
        q, da, db = flow_between(pl, pc, sup)
        q, da, db = ws * q, ws * da, ws * db
    f1 = q_reg - q
    f2 = q + f_rest
    k_line = h * pl / ml
    k_ch = h * n * pc / mc
    a = (j_reg - da) * k_line  # h J
    b = -db * k_ch
    c = da * k_line
    d = (db + j_rest) * k_ch
    half_tr = 0.5 * (a + d)
    disc = math.sqrt(max(0.0, 0.25 * (a - d) * (a - d) + b * c))
    if disc > 1e-9 * (1.0 + abs(half_tr)):
        mu1, mu2 = half_tr + disc, half_tr - disc
        p1 = (math.exp(mu1) - 1.0) / mu1 if abs(mu1) > 1e-8 else 1.0 + 0.5 * mu1
        p2 = (math.exp(mu2) - 1.0) / mu2 if abs(mu2) > 1e-8 else 1.0 + 0.5 * mu2
        k1 = p1 / (mu1 - mu2)
        k2 = p2 / (mu2 - mu1)
        m11 = k1 * (a - mu2) + k2 * (a - mu1)
        m22 = k1 * (d - mu2) + k2 * (d - mu1)
        m12 = (k1 + k2) * b
        m21 = (k1 + k2) * c
    else:  # a double eigenvalue: phi1(A) = phi1(mu) I + phi1'(mu) (A - mu I)
        mu = half_tr
        e = math.exp(mu)
        p = (e - 1.0) / mu if abs(mu) > 1e-8 else 1.0 + 0.5 * mu
        dp = (e * (mu - 1.0) + 1.0) / (mu * mu) if abs(mu) > 1e-5 else 0.5 + mu / 3.0
        m11 = p + dp * (a - mu)
        m22 = p + dp * (d - mu)
        m12 = dp * b
        m21 = dp * c
    d_line = h * (m11 * f1 + m12 * f2)
    d_ch = h * (m21 * f1 + m22 * f2)
    if ml + d_line > ml * ps / pl:  # the line never fills past the regulator's pressure
        d_line = ml * (ps / pl - 1.0)
    return d_line, d_ch


def _refill(ml: float, pl: float, ps: float, line: Orifice, h: float) -> float:
    """A supply line's mass after ``h`` of refilling from the regulator alone (its valve shut): one
    exponential Euler step of the line's own flow (exact while the flow is choked or laminar, both linear
    in the line's pressure), never past the regulator's pressure."""
    if pl >= ps:
        return ml
    q, dq = port_flow(ps, pl, line)
    z = -h * dq * pl / ml
    dm = h * q * (1.0 - math.exp(-z)) / z if z > 1e-6 else h * q * (1.0 - 0.5 * z)
    return min(ml + dm, ml * ps / pl)


def clip_pwm(pwm: int) -> int:
    """The duty as the valve driver takes it: a whole count within -255..255."""
    u = int(pwm)
    if u > PWM_MAX:
        return PWM_MAX
    if u < -PWM_MAX:
        return -PWM_MAX
    return u


class PhysicalPlant(PlantBase):
    """The nonlinear pneumatic actuator behind the :class:`~emulator.plant.base.Plant` interface."""

    def __init__(self, params: PhysicalParams | None = None, seed: int | None = None) -> None:
        p = params if params is not None else PhysicalParams()
        self.params = p
        # geometry, SI
        self._a1 = p.area_1_m2
        self._a2 = p.area_2_m2
        self._ar = p.rod_area_m2
        self._stroke_m = p.cylinder.stroke_mm / MM_PER_M
        self._v01 = p.cylinder.dead_volume_1_cm3 * M3_PER_CM3
        self._v02 = p.cylinder.dead_volume_2_cm3 * M3_PER_CM3
        # air
        air = p.air
        self._pa = air.atmosphere_pa
        self._rho_a = air.atmosphere_pa / (R_AIR_J_KG_K * air.temperature_k)
        self._n = air.polytropic_exponent
        self._p_floor = PRESSURE_FLOOR_FRACTION * air.atmosphere_pa
        self._paths = ChamberPaths(p)
        paths = self._paths
        self._supply_1, self._exhaust_1, self._supply_2, self._exhaust_2 = paths.orifices
        self._line_1, self._line_2 = paths.lines
        self._vline_1, self._vline_2 = paths.line_volumes_m3
        self._valves = paths.valve_setup(p.integrator.sample_time_s, p.integrator.max_step_s)
        self._leak_piston = p.leakage.piston_kg_s_pa
        self._leak_rod = p.leakage.rod_seal_kg_s_pa
        # friction and mechanics
        self.friction = make_friction(p.friction)
        """The rod's friction model (:mod:`emulator.plant.friction`), the same as the ODE's."""
        self._moving_mass = p.mechanics.moving_mass_kg
        mounting = MOUNTING_NAMES[p.mechanics.mounting]
        self._gravity = p.mechanics.gravity_m_s2 * gravity_direction(mounting)
        self._cache: dict[
            tuple[int, Pwm, tuple[Armature, ...]], tuple[Substeps, Pwm, tuple[Armature, ...]]
        ] = {}
        super().__init__(p.sensors, p.integrator.sample_time_s, seed, mounting)

    def _reset_state(self) -> None:
        """At rest where ``params.initial`` puts it; payload and supply as the parameters give them."""
        p = self.params
        self._supply_pa = p.air.supply_pa
        self._set_mass(p.mechanics.payload_kg)
        self._x = p.initial.position_mm / MM_PER_M
        self._v = 0.0
        self._stuck = True
        self._clamped = p.initial.clamped
        v1, v2 = self._volumes(self._x)
        self._m1 = mass_kg(p.initial.pressure_1_pa, v1, self._pa, self._rho_a, self._n)
        self._m2 = mass_kg(p.initial.pressure_2_pa, v2, self._pa, self._rho_a, self._n)
        # the lines start charged to the supply (the regulator is on)
        self._ml1 = self._supply_pa * self._vline_1 / (self._pa / self._rho_a)
        self._ml2 = self._supply_pa * self._vline_2 / (self._pa / self._rho_a)
        self._pwm = PWM_START
        self._armatures = initial_armatures(self._valves.layout)
        self._time_s = 0.0

    # -- helpers --------------------------------------------------------------------------------------
    def _volumes(self, x_m: float) -> tuple[float, float]:
        return self._v01 + self._a1 * x_m, self._v02 + self._a2 * (self._stroke_m - x_m)

    def _set_mass(self, payload_kg: float) -> None:
        self._payload = payload_kg
        total = self._moving_mass + payload_kg
        self._inv_mass = 1.0 / total
        self._gravity_force = total * self._gravity

    def _segments(self, u: int) -> Substeps:
        """Substeps of one sample at duty ``u`` (cached per duty and the valves' state before it); advances
        the valves' state."""
        key = (u, self._pwm, self._armatures)
        plan = self._cache.get(key)
        if plan is None:
            plan = schedule(u, self._pwm, self._armatures, self._valves)
            if len(self._cache) >= _SCHEDULE_CACHE_LIMIT:
                self._cache.clear()
            self._cache[key] = plan
        steps, self._pwm, self._armatures = plan
        return steps

    def _pressure_in_bounds(self, p: float, volume_m3: float) -> tuple[float, float]:
        """(pressure, mass) of a chamber whose pressure left the safety net, put back on its edge."""
        p = self._p_floor if p < self._p_floor else PRESSURE_CEILING_FACTOR * self._supply_pa
        return p, mass_kg(p, volume_m3, self._pa, self._rho_a, self._n)

    # -- the board's side -------------------------------------------------------------------------
    def step(self, pwm: int) -> None:
        """Hold ``pwm`` (clipped to -255..255) for one sample Ts and integrate the plant over it."""
        self._integrate(self._segments(clip_pwm(pwm)))
        self._time_s += self.ts_s
        self._sample_sensors()

    def _integrate(self, steps: Substeps) -> None:
        """Advance the state over one sample's substeps by the scheme of the module docstring.

        Per substep: drift x half a step; the chamber pressures at mid-step and each chamber's mass step
        (with its line's, where it has one: :func:`_line_step`); the kick of v with the forces at mid-step;
        drift the second half. Everything the loop needs is a local variable, and only rare events (an end
        stop, the pressure safety net, a large mass step, a line) call out of it: this loop is the plant's
        hot path.

        It stays one function past 80 lines for that reason: split into its steps (each chamber's inflow,
        its mass step, the bound on the step, the kick), called per substep, the plant step took 11 %
        longer on the default plant and 10 % with every mechanism on (median of 11 alternating runs of
        1000 samples of ``benchmarks/bench_plant.py``'s free input, 90 -> 100 us and 154 -> 169 us per
        sample), against a budget of 2 %.
        """
        x, v, m1, m2, stuck = self._x, self._v, self._m1, self._m2, self._stuck
        ml1, ml2 = self._ml1, self._ml2
        clamped = self._clamped
        a1, a2, stroke = self._a1, self._a2, self._stroke_m
        v01, v02 = self._v01, self._v02
        pa, n_poly, inv_rho_a = self._pa, self._n, 1.0 / self._rho_a
        isothermal = n_poly == 1.0  # x ** 1.0 is x: skip the power (a fifth of a substep's cost)
        ps = self._supply_pa
        p_floor, p_ceil = self._p_floor, PRESSURE_CEILING_FACTOR * ps
        pa_ar = pa * self._ar
        sup1, exh1, sup2, exh2 = self._supply_1, self._exhaust_1, self._supply_2, self._exhaust_2
        line1, line2 = self._line_1, self._line_2
        kl1 = pa * inv_rho_a / self._vline_1 if line1 is not None else 0.0  # line pressure per kg
        kl2 = pa * inv_rho_a / self._vline_2 if line2 is not None else 0.0
        c_pis, c_rod = self._leak_piston, self._leak_rod
        friction = self.friction
        breakaway, c_visc, sliding = friction.breakaway_n, friction.viscous_n_s_m, friction.sliding_function()
        inv_m, f_grav = self._inv_mass, self._gravity_force
        for n_sub, h, ws1, we1, ws2, we2 in steps:
            # viscous term by the same stiffness-adaptive theta-method as the masses (z = h c / m):
            # trapezoidal when mild, backward Euler when stiff, never ringing
            zv = h * c_visc * inv_m
            theta_v = (1.0 + 2.0 * zv) / (2.0 + 2.0 * zv)
            damp = 1.0 / (1.0 + theta_v * zv)
            keep = 1.0 - (1.0 - theta_v) * zv
            hm = h * inv_m
            hh = 0.5 * h
            # a line behind a valve shut on the supply side refills alone over the whole stretch
            if line1 is not None and not ws1:
                ml1 = _refill(ml1, kl1 * ml1, ps, line1, n_sub * h)
            if line2 is not None and not ws2:
                ml2 = _refill(ml2, kl2 * ml2, ps, line2, n_sub * h)
            for _ in range(n_sub):
                # drift half a step (leapfrog: the pressures and forces are taken at mid-step)
                if not stuck:
                    x += hh * v
                    if x <= 0.0 or x >= stroke:
                        x, v, stuck = _end_stop(x, stroke)
                vol1 = v01 + a1 * x
                vol2 = v02 + a2 * (stroke - x)
                rho1 = m1 * inv_rho_a / vol1  # densities relative to the atmosphere's
                rho2 = m2 * inv_rho_a / vol2
                p1 = pa * (rho1 if isothermal else rho1**n_poly)
                p2 = pa * (rho2 if isothermal else rho2**n_poly)
                if p1 < p_floor or p1 > p_ceil:  # safety net only (never reached in normal operation)
                    p1, m1 = self._pressure_in_bounds(p1, vol1)
                if p2 < p_floor or p2 > p_ceil:
                    p2, m2 = self._pressure_in_bounds(p2, vol2)
                # pneumatics: each chamber's net inflow f (kg/s) and its derivative j = df/dP, the
                # supply flow apart where the chamber has a line (it steps with its line)
                f1 = 0.0
                j1 = 0.0
                f2 = -c_rod * (p2 - pa)
                j2 = -c_rod
                src1 = ps if line1 is None else kl1 * ml1
                src2 = ps if line2 is None else kl2 * ml2
                if ws1 and line1 is None:
                    q, dq = port_flow(ps, p1, sup1)
                    f1 += ws1 * q
                    j1 += ws1 * dq
                if we1:
                    q, dq = port_flow(pa, p1, exh1)
                    f1 += we1 * q
                    j1 += we1 * dq
                if ws2 and line2 is None:
                    q, dq = port_flow(ps, p2, sup2)
                    f2 += ws2 * q
                    j2 += ws2 * dq
                if we2:
                    q, dq = port_flow(pa, p2, exh2)
                    f2 += we2 * q
                    j2 += we2 * dq
                # linearly implicit mass step, theta = 1/2 (2nd order) when non-stiff -> 1 (L-stable) when
                # stiff: with z = -h df/dm >= 0, dm = h f / (1 + theta z), theta = (1 + 2z) / (2 + 2z); the
                # update factor of a decaying mode, (2 + z) / (2 + 2z + z(1 + 2z)), stays in (0, 1]
                if line1 is None:
                    z1 = -h * j1 * n_poly * p1 / m1
                    dm1 = h * f1 * (1.0 - exp(-z1)) / z1 if z1 > 1e-6 else h * f1 * (1.0 - 0.5 * z1)
                elif ws1:
                    dml1, dm1 = _line_step(h, ps, src1, ml1, line1, ws1, sup1, p1, m1, n_poly, f1, j1)
                    ml1 += dml1
                else:  # valve shut on the supply side: the chamber steps alone (its line refilled above)
                    z1 = -h * j1 * n_poly * p1 / m1
                    dm1 = h * f1 * (1.0 - exp(-z1)) / z1 if z1 > 1e-6 else h * f1 * (1.0 - 0.5 * z1)
                if line2 is None:
                    z2 = -h * j2 * n_poly * p2 / m2
                    dm2 = h * f2 * (1.0 - exp(-z2)) / z2 if z2 > 1e-6 else h * f2 * (1.0 - 0.5 * z2)
                elif ws2:
                    dml2, dm2 = _line_step(h, ps, src2, ml2, line2, ws2, sup2, p2, m2, n_poly, f2, j2)
                    ml2 += dml2
                else:
                    z2 = -h * j2 * n_poly * p2 / m2
                    dm2 = h * f2 * (1.0 - exp(-z2)) / z2 if z2 > 1e-6 else h * f2 * (1.0 - 0.5 * z2)
                # piston leak, linearly implicit in P1 - P2 and the same mass out of 1 as into 2
                if c_pis:
                    dm_leak = h * c_pis * (p1 - p2) / (1.0 + h * c_pis * n_poly * (p1 / m1 + p2 / m2))
                    dm1 -= dm_leak
                    dm2 += dm_leak
                # no step may carry a chamber past the pressure of what it is connected to
                # (Bernoulli: p (1 + 2 n r) bounds the new pressure from above, p (1 + n r) from below)
                r1 = dm1 / m1
                if (
                    r1 > LARGE_STEP
                    or r1 < -LARGE_STEP
                    or (r1 > 0.0 and p1 < src1 < p1 * (1.0 + 2.0 * n_poly * r1))
                    or (r1 < 0.0 and p1 > pa > p1 * (1.0 + n_poly * r1))
                ):
                    dm1 = _limit_step(dm1, m1, p1, n_poly, ws1 > 0.0, we1 > 0.0, src1, pa, p2, c_pis > 0.0)
                r2 = dm2 / m2
                if (
                    r2 > LARGE_STEP
                    or r2 < -LARGE_STEP
                    or (r2 > 0.0 and p2 < src2 < p2 * (1.0 + 2.0 * n_poly * r2))
                    or (r2 < 0.0 and p2 > pa > p2 * (1.0 + n_poly * r2))
                ):
                    dm2 = _limit_step(
                        dm2, m2, p2, n_poly, ws2 > 0.0, we2 > 0.0 or c_rod > 0.0, src2, pa, p1, c_pis > 0.0
                    )
                # the force acts with the pressures at mid-step: masses half-way through their update
                g1 = 1.0 + 0.5 * dm1 / m1
                g2 = 1.0 + 0.5 * dm2 / m2
                p1 *= g1 if isothermal else g1**n_poly
                p2 *= g2 if isothermal else g2**n_poly
                m1 += dm1
                m2 += dm2
                if clamped:
                    continue
                # kick: v over the whole step, the viscous term implicit; the friction model's stick/slip
                # rule (held while |net force| <= breakaway) and a projection onto v = 0 at a sign change
                f_net = p1 * a1 - p2 * a2 - pa_ar + f_grav
                if stuck:  # at a stop, a force into it only presses the rod against it
                    if f_net > breakaway and x < stroke:
                        v = hm * (f_net - breakaway) * damp
                        stuck = False
                    elif f_net < -breakaway and x > 0.0:
                        v = hm * (f_net + breakaway) * damp
                        stuck = False
                elif v > 0.0:
                    v = (v * keep + hm * (f_net - sliding(v))) * damp
                    if v <= 0.0:
                        v = 0.0
                        stuck = True
                else:
                    v = (v * keep + hm * (f_net + sliding(-v))) * damp
                    if v >= 0.0:
                        v = 0.0
                        stuck = True
                # drift the second half step
                if not stuck:
                    x += hh * v
                    if x <= 0.0 or x >= stroke:
                        x, v, stuck = _end_stop(x, stroke)
        self._x, self._v, self._m1, self._m2, self._stuck = x, v, m1, m2, stuck
        self._ml1, self._ml2 = ml1, ml2

    # -- fixture --------------------------------------------------------------------------------------
    def set_payload_kg(self, mass_kg: float) -> None:
        """Attach or remove a payload; attaching to a moving rod conserves momentum (inelastic)."""
        if not isinstance(mass_kg, int | float) or not math.isfinite(mass_kg) or mass_kg < 0.0:
            raise InvalidParameterError("payload_kg", f"must be finite and >= 0, got {mass_kg!r}")
        old_total = self._moving_mass + self._payload
        self._set_mass(float(mass_kg))
        new_total = self._moving_mass + self._payload
        if new_total > old_total:  # the payload picked up at rest takes momentum from the rod
            self._v *= old_total / new_total

    def set_clamped(self, clamped: bool) -> None:
        """Clamp the rod where it is now (its velocity becomes 0) or release it (at rest, stuck)."""
        self._clamped = bool(clamped)
        if self._clamped:
            self._v = 0.0
            self._stuck = True

    def set_supply_pa(self, supply_pa: float) -> None:
        """Set the absolute supply pressure (must exceed atmosphere), effective from the next step."""
        if not isinstance(supply_pa, int | float) or not math.isfinite(supply_pa) or supply_pa <= self._pa:
            raise InvalidParameterError(
                "supply_pa", f"must be finite and > atmosphere {self._pa} Pa, got {supply_pa!r}"
            )
        self._supply_pa = float(supply_pa)

    # -- truth ----------------------------------------------------------------------------------------
    @property
    def position_mm(self) -> float:
        """Rod position in mm (0 = fully retracted, stroke = fully extended)."""
        return self._x * MM_PER_M

    @property
    def velocity_mm_s(self) -> float:
        """Rod velocity in mm/s (0 when stuck, clamped or at a stop)."""
        return self._v * MM_PER_M

    @property
    def force_n(self) -> float:
        """Force the chamber pressures exert on the rod, F = P1 A1 - P2 A2 - Pa Ar (N)."""
        p1, p2 = self.pressures_pa
        return p1 * self._a1 - p2 * self._a2 - self._pa * self._ar

    @property
    def pressures_pa(self) -> tuple[float, float]:
        """Absolute chamber pressures (P1 cap side, P2 rod side), Pa."""
        v1, v2 = self._volumes(self._x)
        return (
            pressure_pa(self._m1, v1, self._pa, self._rho_a, self._n),
            pressure_pa(self._m2, v2, self._pa, self._rho_a, self._n),
        )

    @property
    def line_pressures_pa(self) -> tuple[float, float]:
        """Absolute pressure in each chamber's supply line (the regulator's where a line has no volume)."""
        k = self._pa / self._rho_a
        return (
            k * self._ml1 / self._vline_1 if self._line_1 is not None else self._supply_pa,
            k * self._ml2 / self._vline_2 if self._line_2 is not None else self._supply_pa,
        )

    @property
    def line_masses_kg(self) -> tuple[float, float]:
        """Air masses in the supply lines (0 where a line has no volume)."""
        return self._ml1, self._ml2

    @property
    def valve_lifts(self) -> tuple[float, ...]:
        """Each valve armature's lift at the end of the last sample, 0 closed .. 1 open (in the order of
        the arrangement's armatures, emulator/plant/valves.py)."""
        return tuple(a.lift for a in self._armatures)

    @property
    def air_masses_kg(self) -> tuple[float, float]:
        """Air masses of the two chambers, kg."""
        return self._m1, self._m2

    @property
    def volumes_m3(self) -> tuple[float, float]:
        """Chamber volumes V1, V2 including the dead volumes, m^3."""
        return self._volumes(self._x)

    @property
    def stuck(self) -> bool:
        """Whether static friction holds the rod (or it rests at a stop or is clamped)."""
        return self._stuck

    @property
    def clamped(self) -> bool:
        """Whether the fixture holds the rod."""
        return self._clamped

    @property
    def payload_kg(self) -> float:
        """Payload currently on the rod."""
        return self._payload

    @property
    def supply_pa(self) -> float:
        """Current absolute supply pressure."""
        return self._supply_pa

    @property
    def time_s(self) -> float:
        """Simulated time since construction."""
        return self._time_s
