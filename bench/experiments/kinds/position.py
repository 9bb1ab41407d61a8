"""Position PFC-O experiments with the rod free: step, one step of a sweep, and multistep (paper Table 1,
Figure 13)."""

from __future__ import annotations

from types import MappingProxyType

from bench.experiments import registers as reg
from bench.experiments.common import (
    PRE,
    SETTLE,
    check_levels,
    check_step,
    hold_position,
    position_param,
    positions_param,
    seconds_param,
)
from bench.experiments.common import ticks as to_ticks
from bench.experiments.kind import ExperimentKind, Params
from bench.experiments.params import ParamError, ParamSpec
from bench.experiments.plan import Plan, Record, Write
from bench.report.kinds import normalized_overlay, overlay, steps_report


def _check_step(p: Params) -> None:
    check_step(p, "start_mm", "target_mm", "mm")


def _build_step(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    pre = to_ticks(p, "pre_s")
    steps = (
        *hold_position(0, p["start_mm"]),
        Write(settle + pre, {reg.POSITION_SETPOINT: p["target_mm"]}, "step"),
    )
    return Plan("position_step", steps, Record(settle, to_ticks(p, "duration_s")), MappingProxyType(dict(p)))


POSITION_STEP = ExperimentKind(
    name="position_step",
    doc="Hold start_mm, then step the position setpoint to target_mm (rod free).",
    params={
        "start_mm": position_param("start_mm", "position held before the step"),
        "target_mm": position_param("target_mm", "position setpoint after the step"),
        "pre_s": PRE,
        "duration_s": seconds_param("duration_s", "recorded time, step included", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_step,
    check=_check_step,
    quantity="position",
    report=steps_report(
        "position",
        overlay(
            "Position step",
            "fig_position_step.png",
            "Position step responses with setpoint and control signal (the paper's Table 1; its position "
            "step figure is unnumbered in the text)",
        ),
    ),
)


def _sweep_endpoints(p: Params) -> tuple[float, float]:
    """(start, target) of a sweep step: ``step_mm`` centred on ``around_mm`` (step_mm < 0 retracts)."""
    half = 0.5 * p["step_mm"]
    return p["around_mm"] - half, p["around_mm"] + half


def _check_sweep_step(p: Params) -> None:
    if p["step_mm"] == 0.0:
        raise ParamError("step_mm", "is 0: no step")
    lo, hi = reg.engineering_range(reg.POSITION_SETPOINT)
    for end in _sweep_endpoints(p):
        if not lo <= end <= hi:
            raise ParamError(
                "step_mm",
                f"{p['step_mm']:g} mm about {p['around_mm']:g} mm reaches {end:g} mm, outside the stroke "
                f"{lo:g}..{hi:g} mm",
            )
    if not p["duration_s"] > p["pre_s"]:
        raise ParamError("duration_s", f"must exceed pre_s ({p['pre_s']:g} s) so the step is recorded")


def _build_sweep_step(p: Params) -> Plan:
    start, target = _sweep_endpoints(p)
    return _build_step({**p, "start_mm": start, "target_mm": target})


POSITION_STEP_SWEEP = ExperimentKind(
    name="position_step_sweep",
    doc="One step of a sweep of Table 1 steps: hold around_mm - step_mm/2, then step to around_mm + "
    "step_mm/2 (step_mm > 0 extends, < 0 retracts); sweep step_mm over amplitudes and both signs.",
    params={
        "around_mm": position_param("around_mm", "centre of the step (mid-stroke)", 100.0),
        "step_mm": ParamSpec(
            "step_mm", "float", "mm", -200.0, 200.0, "signed step (> 0 extends)", sweepable=True
        ),
        "pre_s": PRE,
        "duration_s": seconds_param("duration_s", "recorded time, step included", minimum=0.01),
        "settle_s": SETTLE,
    },
    build=_build_sweep_step,
    check=_check_sweep_step,
    quantity="position",
    report=steps_report(
        "position",
        normalized_overlay(
            "Position step sweep",
            "fig_position_step_sweep.png",
            "Table 1 sweep: every step's response as a fraction of its step, against the time since the step",
        ),
    ),
)


def _check_multistep(p: Params) -> None:
    check_levels(p, "start_mm", "levels_mm", "mm")


def _build_multistep(p: Params) -> Plan:
    settle = to_ticks(p, "settle_s")
    pre = to_ticks(p, "pre_s")
    hold = to_ticks(p, "hold_s")
    levels = p["levels_mm"]
    steps = [*hold_position(0, p["start_mm"])]
    for i, level in enumerate(levels):
        steps.append(Write(settle + pre + i * hold, {reg.POSITION_SETPOINT: level}, f"step {i + 1}"))
    record = Record(settle, pre + len(levels) * hold)
    return Plan("position_multistep", tuple(steps), record, MappingProxyType(dict(p)))


POSITION_MULTISTEP = ExperimentKind(
    name="position_multistep",
    doc="Hold start_mm, then step the position setpoint through levels_mm, hold_s each (rod free).",
    params={
        "start_mm": position_param("start_mm", "position held before the first step"),
        "levels_mm": positions_param("levels_mm", "successive position setpoints"),
        "hold_s": seconds_param("hold_s", "time each level is held", minimum=0.01),
        "pre_s": PRE,
        "settle_s": SETTLE,
    },
    build=_build_multistep,
    check=_check_multistep,
    quantity="position",
    report=steps_report(
        "position",
        overlay(
            "Position multistep", "fig13_position_multistep.png", "Figure 13: position multistep responses"
        ),
    ),
)

KINDS = (POSITION_STEP, POSITION_STEP_SWEEP, POSITION_MULTISTEP)
