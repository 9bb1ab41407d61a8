"""ISO 6358 flow through a valve port and the chamber gas law: pure scalar functions (no numpy).

Mass flow from upstream pressure Pu to downstream Pd through a path of sonic conductance C and critical
pressure ratio b (ISO 6358-1; Richer & Hurmuzlu 2000), with k = C rho0 sqrt(T0 / T):

- choked, Pd / Pu <= b:            m = k Pu
- subsonic, b < Pd / Pu <= b_lam:  m = k Pu sqrt(1 - ((Pd/Pu - b) / (1 - b))^2)
- laminar, Pd / Pu > b_lam:        m = g_lam (Pu - Pd), g_lam = k phi(b_lam) / (1 - b_lam)

The laminar branch makes the flow linear (and smooth) at zero pressure difference and continuous at
b_lam. Chamber gas: polytropic, P = Pa (rho / rho_a)^n with rho_a = Pa / (R T).
"""

from __future__ import annotations

import math
from typing import NamedTuple

ATMOSPHERE_PA: float = 101_325.0
"""Standard atmosphere: the default absolute pressure of the exhaust and of the rod side's outside."""

R_AIR_J_KG_K: float = 287.05
"""Specific gas constant of dry air."""

T_REF_K: float = 293.15
"""ISO 8778 standard reference atmosphere temperature T0 (20 C), the reference of ISO 6358 flow."""

RHO_REF_KG_M3: float = 1.185
"""ISO 8778 standard reference atmosphere density rho0 (20 C, 100 kPa, 65 % RH)."""

DM3_S_BAR_TO_M3_S_PA: float = 1e-3 / 1e5
"""An ISO 6358 sonic conductance in dm^3/(s bar), the datasheet unit, in m^3/(s Pa)."""


def choked_flow_coefficient(conductance_dm3_s_bar: float, temperature_k: float) -> float:
    """k = C rho0 sqrt(T0 / T) in kg/(s Pa): the choked mass flow per Pa of upstream pressure of a path of
    sonic conductance ``conductance_dm3_s_bar`` carrying air at ``temperature_k``."""
    return conductance_dm3_s_bar * (RHO_REF_KG_M3 * math.sqrt(T_REF_K / temperature_k) * DM3_S_BAR_TO_M3_S_PA)


class Orifice(NamedTuple):
    """Precomputed constants of one flow path (see the module docstring)."""

    k: float
    """C rho0 sqrt(T0 / T), kg/(s Pa): choked mass flow per Pa of upstream pressure."""
    b: float
    """Critical pressure ratio."""
    inv_1mb: float
    """1 / (1 - b)."""
    b_lam: float
    """Pressure ratio above which the flow is laminar."""
    g_lam: float
    """Laminar conductance, kg/(s Pa)."""


def make_orifice(k: float, b: float, b_lam: float) -> Orifice:
    """The :class:`Orifice` of a path of choked conductance ``k`` (kg/(s Pa)), ratios ``b``, ``b_lam``."""
    s = (b_lam - b) / (1.0 - b)
    phi_lam = math.sqrt(1.0 - s * s)
    return Orifice(k, b, 1.0 / (1.0 - b), b_lam, k * phi_lam / (1.0 - b_lam))


def port_flow(p_src: float, p_ch: float, o: Orifice) -> tuple[float, float]:
    """Mass flow (kg/s) INTO a chamber at ``p_ch`` from a reservoir at ``p_src`` (negative: out of it),
    by ISO 6358 (module docstring), and its derivative with respect to ``p_ch`` (kg/(s Pa), always <= 0).
    """
    if p_src >= p_ch:  # inflow: the reservoir is upstream
        r = p_ch / p_src
        if r <= o.b:
            return o.k * p_src, 0.0
        if r < o.b_lam:
            s = (r - o.b) * o.inv_1mb
            phi = math.sqrt(1.0 - s * s)
            return o.k * p_src * phi, -o.k * s * o.inv_1mb / phi
        return o.g_lam * (p_src - p_ch), -o.g_lam
    r = p_src / p_ch  # outflow: the chamber is upstream
    if r <= o.b:
        return -o.k * p_ch, -o.k
    if r < o.b_lam:
        s = (r - o.b) * o.inv_1mb
        phi = math.sqrt(1.0 - s * s)
        dphi_dr = -s * o.inv_1mb / phi
        return -o.k * p_ch * phi, -o.k * (phi - r * dphi_dr)
    return -o.g_lam * (p_ch - p_src), -o.g_lam


def flow_between(p_a: float, p_b: float, o: Orifice) -> tuple[float, float, float]:
    """Mass flow (kg/s) from a node at ``p_a`` into a node at ``p_b`` through ``o`` (negative: from b into
    a), by ISO 6358, and its derivatives with respect to ``p_a`` (>= 0) and ``p_b`` (<= 0)."""
    if p_a >= p_b:
        r = p_b / p_a
        if r <= o.b:
            return o.k * p_a, o.k, 0.0
        if r < o.b_lam:
            s = (r - o.b) * o.inv_1mb
            phi = math.sqrt(1.0 - s * s)
            dphi = -s * o.inv_1mb / phi
            return o.k * p_a * phi, o.k * (phi - r * dphi), o.k * dphi
        return o.g_lam * (p_a - p_b), o.g_lam, -o.g_lam
    if not p_b > p_a:  # a NaN: neither way round is upstream, and swapping them would recurse for ever
        raise ValueError(f"flow between pressures {p_a!r} and {p_b!r} Pa: not a number")
    q, d_b, d_a = flow_between(p_b, p_a, o)
    return -q, -d_a, -d_b


def _phi(r: float, b: float) -> float:
    """ISO 6358's subsonic factor at pressure ratio ``r`` (1 when choked)."""
    if r <= b:
        return 1.0
    s = (r - b) / (1.0 - b)
    return math.sqrt(max(0.0, 1.0 - s * s))


def series_conductance(c1: float, b1: float, c2: float, b2: float) -> tuple[float, float]:
    """(C, b) of two ISO 6358 elements in series, ``c1`` upstream: C from the choked flow of the pair (the
    downstream element choked at the pressure x Pu between them, c1 phi1(x) = c2 x, or the upstream element
    choked when c2 b1 >= c1), b from the pair's pressure drop at small flows, where each element's drop is
    q^2 (1 - b_i) / (2 C_i^2 rho^2 P): (1 - b) / C^2 = sum (1 - b_i) / C_i^2. A zero conductance is no
    element (the other is returned)."""
    if c1 <= 0.0:
        return c2, b2
    if c2 <= 0.0:
        return c1, b1
    if c2 * b1 >= c1:
        c = c1
    else:
        lo, hi = b1, 1.0
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            if c1 * _phi(mid, b1) - c2 * mid > 0.0:
                lo = mid
            else:
                hi = mid
        c = c2 * 0.5 * (lo + hi)
    b = 1.0 - c * c * ((1.0 - b1) / (c1 * c1) + (1.0 - b2) / (c2 * c2))
    return c, max(0.0, b)


def pressure_pa(mass_kg: float, volume_m3: float, p_atm_pa: float, rho_atm_kg_m3: float, n: float) -> float:
    """Polytropic chamber pressure P = Pa (rho / rho_a)^n with rho = mass / volume."""
    return p_atm_pa * (mass_kg / (rho_atm_kg_m3 * volume_m3)) ** n


def mass_kg(pressure: float, volume_m3: float, p_atm_pa: float, rho_atm_kg_m3: float, n: float) -> float:
    """Air mass of a chamber at ``pressure`` (Pa), the inverse of :func:`pressure_pa`."""
    return rho_atm_kg_m3 * volume_m3 * (pressure / p_atm_pa) ** (1.0 / n)
