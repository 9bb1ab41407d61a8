"""Force PFC-O experiments with the rod clamped: step, one step of a sweep, and multistep (paper Table 2,
Figures 12, 14, 15).

Each ends by bringing the force to 0 N and releasing the clamp (see ``release_clamp``).
"""

from __future__ import annotations

from types import MappingProxyType

from bench.experiments import registers as reg
from bench.experiments.common import (
    PRE,
    SETTLE,
    check_levels,
    check_step,
    force_param,
    forces_param,
    hold_position,
    position_param,
    release_clamp,
    seconds_param,
)
from bench.experiments.common import ticks as to_ticks
from bench.experiments.kind import ExperimentKind, Params
from bench.experiments.params import ParamError, ParamSpec
from bench.experiments.plan import Fixture, Plan, Record, Step, Write
from bench.report.kinds import normalized_overlay, overlay, side_by_side, steps_report
from protocol.constants import Mode


def _clamp_and_hold_force(p: Params) -> tuple[Step, ...]:
    """Setup: hold clamp_mm, clamp the rod there after settle_s, then force PFC-O holding start_n."""
    settle = to_ticks(p, "settle_s")
    return (
        *hold_position(0, p["clamp_mm"]),
        Fixture(settle, clamped=True, label="clamp rod"),
        Write(settle, {reg.FORCE_SETPOINT: p["start_n"], reg.MODE: int(Mode.FORCE)}, "hold force"),
    )


def _check_step(p: Params) -> None:
    check_step(p, "start_n", "target_n", "N")


def _build_step(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    pre = to_ticks(p, "pre_s")
    start = 2 * settle
    record = Record(start, to_ticks(p, "duration_s"))
    steps = (
        *_clamp_and_hold_force(p),
        Write(start + pre, {reg.FORCE_SETPOINT: p["target_n"]}, "step"),
        *release_clamp(record.end),
    )
    return Plan("force_step", steps, record, MappingProxyType(dict(p)))


_CLAMP = position_param("clamp_mm", "rod position where the rod is clamped")
_START = force_param("start_n", "force held before the step", 0.0)

FORCE_STEP = ExperimentKind(
    name="force_step",
    doc="Clamp the rod at clamp_mm, hold start_n, then step the force setpoint to target_n.",
    params={
        "clamp_mm": _CLAMP,
        "start_n": _START,
        "target_n": force_param("target_n", "force setpoint after the step"),
        "pre_s": PRE,
        "duration_s": seconds_param("duration_s", "recorded time, step included", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_step,
    check=_check_step,
    quantity="force",
    report=steps_report(
        "force",
        overlay(
            "Force step", "fig14_force_step.png", "Figure 14: force step responses (rod clamped, Table 2)"
        ),
    ),
)


def _sweep_endpoints(p: Params) -> tuple[float, float]:
    """(start, target) of a sweep step: base_n -> base_n + step_n up, base_n + |step_n| -> base_n down."""
    step = p["step_n"]
    start = p["base_n"] if step > 0 else p["base_n"] - step
    return start, start + step


def _check_sweep_step(p: Params) -> None:
    if p["step_n"] == 0.0:
        raise ParamError("step_n", "is 0: no step")
    lo, hi = reg.engineering_range(reg.FORCE_SETPOINT)
    for end in _sweep_endpoints(p):
        if not lo <= end <= hi:
            raise ParamError(
                "step_n",
                f"{p['step_n']:g} N from {p['base_n']:g} N reaches {end:g} N, outside {lo:g}..{hi:g} N",
            )
    if not p["duration_s"] > p["pre_s"]:
        raise ParamError("duration_s", f"must exceed pre_s ({p['pre_s']:g} s) so the step is recorded")


def _build_sweep_step(p: Params) -> Plan:
    start, target = _sweep_endpoints(p)
    return _build_step({**p, "start_n": start, "target_n": target})


FORCE_STEP_SWEEP = ExperimentKind(
    name="force_step_sweep",
    doc="One step of a sweep of Table 2 steps, rod clamped at clamp_mm: from base_n up by step_n > 0, or "
    "from base_n + |step_n| back down to base_n for step_n < 0; sweep step_n over amplitudes and both signs.",
    params={
        "clamp_mm": _CLAMP,
        "base_n": force_param("base_n", "the force the steps start from (up) or return to (down)", 0.0),
        "step_n": ParamSpec(
            "step_n", "float", "N", -240.0, 240.0, "signed step (> 0 up from base_n)", sweepable=True
        ),
        "pre_s": PRE,
        "duration_s": seconds_param("duration_s", "recorded time, step included", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_sweep_step,
    check=_check_sweep_step,
    quantity="force",
    report=steps_report(
        "force",
        normalized_overlay(
            "Force step sweep",
            "fig_force_step_sweep.png",
            "Table 2 sweep: every step's response as a fraction of its step, against the time since the step",
        ),
    ),
)


def _check_multistep(p: Params) -> None:
    check_levels(p, "start_n", "levels_n", "N")


def _build_multistep(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    pre = to_ticks(p, "pre_s")
    hold = to_ticks(p, "hold_s")
    start = 2 * settle
    steps: list[Step] = [*_clamp_and_hold_force(p)]
    for i, level in enumerate(p["levels_n"]):
        steps.append(Write(start + pre + i * hold, {reg.FORCE_SETPOINT: level}, f"step {i + 1}"))
    record = Record(start, pre + len(p["levels_n"]) * hold)
    steps.extend(release_clamp(record.end))
    return Plan("force_multistep", tuple(steps), record, MappingProxyType(dict(p)))


FORCE_MULTISTEP = ExperimentKind(
    name="force_multistep",
    doc="Clamp the rod at clamp_mm, hold start_n, then step the force setpoint through levels_n.",
    params={
        "clamp_mm": _CLAMP,
        "start_n": _START,
        "levels_n": forces_param("levels_n", "successive force setpoints"),
        "hold_s": seconds_param("hold_s", "time each level is held", minimum=0.01),
        "pre_s": PRE,
        "settle_s": SETTLE,
    },
    build=_build_multistep,
    check=_check_multistep,
    quantity="force",
    report=steps_report(
        "force",
        overlay(
            "Force multistep",
            "fig12_force_multistep.png",
            "Figure 12: force multistep responses, simulation and experiment",
        ),
        side_by_side(
            "Force multistep",
            "fig15_force_multistep.png",
            "Figure 15: force multistep responses with control signals, per column",
        ),
    ),
)

KINDS = (FORCE_STEP, FORCE_STEP_SWEEP, FORCE_MULTISTEP)
