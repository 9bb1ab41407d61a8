"""The flow paths of the two chambers, built once from the parameters: what each valve path passes when
fully open, the supply lines, and the valves' schedule setup.

Chamber i's supply path runs regulator -> line restriction -> [line volume] -> valve -> port restriction ->
chamber; its exhaust path chamber -> port restriction -> valve -> atmosphere (``SupplyParams``,
``ValveParams``). Elements in series with no volume between them are one ISO 6358 element
(:func:`emulator.plant.flow.series_conductance`): with a line volume the line restriction is its own
element (regulator to line) and the valve path starts at the line; without one it is part of the valve
path. A partly open valve passes s C_v in series with the rest of its path (:func:`emulator.plant.valves.
series_weight`, whose ratio r = C_v / C_rest is computed here with the inverse-square rule
1 / C_rest^2 = sum 1 / C_j^2).
"""

from __future__ import annotations

import math

from emulator.plant.flow import Orifice, choked_flow_coefficient, make_orifice, series_conductance
from emulator.plant.physical_params import PhysicalParams
from emulator.plant.units import M3_PER_CM3
from emulator.plant.valves import LAYOUTS, ArmatureTiming, ValveSetup


def _rest_ratio(c_valve: float, others: list[float]) -> float:
    """C_v / C_rest for the elements ``others`` in series with the valve (0 when there are none)."""
    inv = sum(1.0 / (c * c) for c in others if c > 0.0)
    return c_valve * math.sqrt(inv) if inv > 0.0 else 0.0


def _lam(b_lam: float, b: float) -> float:
    """The laminar ratio of a series element: the valve's, kept above the element's critical ratio."""
    return max(b_lam, min(0.9999, b + 1e-3))


class ChamberPaths:
    """The two chambers' paths (see the module docstring)."""

    def __init__(self, p: PhysicalParams) -> None:
        vp, sp, t = p.valves, p.supply, p.air.temperature_k
        b_valve, b_lam, b_line = vp.critical_ratio, vp.laminar_ratio, sp.critical_ratio
        orifices: list[Orifice] = []
        ratios: list[float] = []
        lines: list[Orifice | None] = []
        volumes: list[float] = []
        for chamber in (1, 2):
            c_s = getattr(vp, f"c_supply_{chamber}_dm3_s_bar")
            c_e = getattr(vp, f"c_exhaust_{chamber}_dm3_s_bar")
            c_line, c_port = sp.line_conductance(chamber), sp.port_conductance(chamber)
            volume = sp.line_volume_cm3(chamber) * M3_PER_CM3
            upstream = []  # the line restriction, when it has no volume of its own
            if volume > 0.0:
                k_line = choked_flow_coefficient(c_line, t)
                lines.append(make_orifice(k_line, b_line, b_lam))
            else:
                lines.append(None)
                if c_line > 0.0:
                    upstream.append(c_line)
            supply_c, supply_b = c_s, b_valve
            for c in upstream:
                supply_c, supply_b = series_conductance(c, b_line, supply_c, supply_b)
            supply_c, supply_b = series_conductance(supply_c, supply_b, c_port, b_line)
            exhaust_c, exhaust_b = series_conductance(c_port, b_line, c_e, b_valve)
            orifices.append(
                make_orifice(choked_flow_coefficient(supply_c, t), supply_b, _lam(b_lam, supply_b))
            )
            orifices.append(
                make_orifice(choked_flow_coefficient(exhaust_c, t), exhaust_b, _lam(b_lam, exhaust_b))
            )
            ratios += [_rest_ratio(c_s, [*upstream, c_port]), _rest_ratio(c_e, [c_port])]
            volumes.append(volume)
        self.orifices: tuple[Orifice, Orifice, Orifice, Orifice] = (
            orifices[0],
            orifices[1],
            orifices[2],
            orifices[3],
        )
        """Fully open supply 1, exhaust 1, supply 2, exhaust 2 (a supply path from the line where there
        is one, else from the regulator)."""
        self.lines: tuple[Orifice | None, Orifice | None] = (lines[0], lines[1])
        """Each chamber's line restriction from the regulator into its line volume (None: no line volume)."""
        self.line_volumes_m3: tuple[float, float] = (volumes[0], volumes[1])
        self.ratios: tuple[float, float, float, float] = (ratios[0], ratios[1], ratios[2], ratios[3])
        self._params = p

    def valve_setup(self, sample_s: float, max_step_s: float) -> ValveSetup:
        """The valves' schedule setup (emulator/plant/valves.py) for these paths."""
        vp = self._params.valves
        timings = tuple(
            ArmatureTiming(
                getattr(vp, f"opening_delay_{c}_s"),
                getattr(vp, f"opening_time_{c}_s"),
                getattr(vp, f"closing_delay_{c}_s"),
                getattr(vp, f"closing_time_{c}_s"),
            )
            for c in (1, 2)
        )
        return ValveSetup(
            LAYOUTS[vp.layout],
            (timings[0], timings[1]),
            self.ratios,
            vp.pwm_period_s,
            sample_s,
            max_step_s,
            averaged=vp.mode == "averaged",
        )
