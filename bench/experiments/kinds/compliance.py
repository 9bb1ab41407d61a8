"""Compliance (stiffness) experiments, eq (41)-(42): without mass (Figures 16-17) and with a mass (Table 3).

The compliance target is the POSITION_SETPOINT register; ks and kI are the KS and KI registers (N/mm and
N/(mm s)); the fixture hangs the mass on the rod (vertical mounting in the emulator's plant). Compliance
control is always entered where the rod already is (target = position, e = 0): the board enters the mode
bumplessly, its integrator taking up the force it measures, so a spring force ks e only acts once the
target then moves (Figure 17's step) or a mass pulls the rod away (Table 3).
"""

from __future__ import annotations

from types import MappingProxyType

from bench.experiments import registers as reg
from bench.experiments.common import (
    PRE,
    SETTLE,
    hold_position,
    position_param,
    register_param,
    require_before,
    seconds_param,
)
from bench.experiments.common import ticks as to_ticks
from bench.experiments.kind import ExperimentKind, Params
from bench.experiments.params import ParamError, ParamSpec
from bench.experiments.plan import Fixture, Plan, Record, Write
from bench.report.kinds import compliance_report, deflection_report
from protocol.constants import Mode


def _compliance_on(tick: int, p: Params, label: str) -> Write:
    values = {
        reg.KS: p["ks_n_per_mm"],
        reg.KI: p["ki"],
        reg.POSITION_SETPOINT: p["target_mm"],
        reg.MODE: int(Mode.COMPLIANCE),
    }
    return Write(tick, values, label)


_KS = ParamSpec(
    "ks_n_per_mm",
    "float",
    "N/mm",
    0.0,
    reg.engineering_range(reg.KS)[1],
    "stiffness ks of eq (41); a list runs one experiment per value",
    sweepable=True,
)
_KI = register_param("ki", reg.KI, "N/(mm s)", "integral gain kI of eq (42)", 0.1)
_TARGET = position_param("target_mm", "compliance target position (eq 41's e = target - position)")


def _check_free(p: Params) -> None:
    if p["ks_n_per_mm"] <= 0.0:
        raise ParamError("ks_n_per_mm", f"must be > 0 N/mm, got {p['ks_n_per_mm']:g}")
    if p["target_mm"] == p["start_mm"]:
        raise ParamError("target_mm", f"equals start_mm ({p['start_mm']:g} mm): no step")
    if not p["duration_s"] > p["pre_s"]:
        raise ParamError("duration_s", f"must exceed pre_s ({p['pre_s']:g} s)")


def _build_free(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    pre = to_ticks(p, "pre_s")
    start = 2 * settle
    steps = (
        *hold_position(0, p["start_mm"]),
        _compliance_on(settle, {**p, "target_mm": p["start_mm"]}, "compliance on"),
        Write(start + pre, {reg.POSITION_SETPOINT: p["target_mm"]}, "target step"),
    )
    return Plan("compliance", steps, Record(start, to_ticks(p, "duration_s")), MappingProxyType(dict(p)))


COMPLIANCE = ExperimentKind(
    name="compliance",
    doc="Compliance control holding start_mm, then its target steps to target_mm (stiffness ks, no mass).",
    params={
        "start_mm": position_param("start_mm", "position held before compliance control starts"),
        "target_mm": _TARGET,
        "ks_n_per_mm": _KS,
        "ki": _KI,
        "pre_s": PRE,
        "duration_s": seconds_param("duration_s", "recorded time", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_free,
    check=_check_free,
    quantity="position",
    report=compliance_report(),
)


def _check_mass(p: Params) -> None:
    if p["ks_n_per_mm"] <= 0.0:
        raise ParamError("ks_n_per_mm", f"must be > 0 N/mm, got {p['ks_n_per_mm']:g}")
    if p["mass_kg"] <= 0.0:
        raise ParamError("mass_kg", f"must be > 0 kg, got {p['mass_kg']:g}")
    if p["apply_s"] <= 0.0:
        raise ParamError("apply_s", "must be > 0 s so the position before the mass is recorded")
    require_before(p, "apply_s", "remove_s")
    require_before(p, "remove_s", "duration_s")


def _build_mass(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    start = 2 * settle
    steps = (
        *hold_position(0, p["target_mm"]),
        _compliance_on(settle, p, "compliance on"),
        Fixture(start + to_ticks(p, "apply_s"), payload_kg=p["mass_kg"], label="mass on"),
        Fixture(start + to_ticks(p, "remove_s"), payload_kg=0.0, label="mass off"),
    )
    return Plan("compliance_mass", steps, Record(start, to_ticks(p, "duration_s")), MappingProxyType(dict(p)))


COMPLIANCE_MASS = ExperimentKind(
    name="compliance_mass",
    doc="Compliance control at target_mm; a mass is hung on the rod at apply_s and removed at remove_s.",
    params={
        "target_mm": _TARGET,
        "ks_n_per_mm": _KS,
        "ki": _KI,
        "mass_kg": ParamSpec(
            "mass_kg", "float", "kg", *reg.fixture_range(reg.PAYLOAD_G), "payload mass", 3.0
        ),
        "apply_s": seconds_param("apply_s", "when the mass is applied, from the record's start"),
        "remove_s": seconds_param("remove_s", "when the mass is removed, from the record's start"),
        "duration_s": seconds_param("duration_s", "recorded time", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_mass,
    check=_check_mass,
    quantity="position",
    report=deflection_report(),
)

KINDS = (COMPLIANCE, COMPLIANCE_MASS)
