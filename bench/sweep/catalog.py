"""The metrics a task's runs give, named before anything runs: what ``sweep check`` holds a criterion to.

A run's metric names come from its kind's report summary (``bench.report.kinds``) flattened by
:mod:`bench.sweep.reduce`, and their shape depends on the run (the steps its plan makes, a compliance run's
target step, Table 3's delays). Rather than keep a second list of them, each run's own reduction is applied
to a stand-in record with the run's shape: the plan's record window, its events at their ticks, the setpoint
its writes give (the last ``*_SETPOINT`` written) and a first-order response to it. Only the names are used;
the nominal run then checks them again on real samples (``bench.sweep.runner``).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path

import numpy as np

from bench.campaign.schema import RunSpec
from bench.experiments.kinds import KINDS
from bench.experiments.plan import Write
from bench.report.kinds import ReportContext
from bench.report.runs import RunData
from bench.sweep import reduce
from protocol.constants import TICK_PERIOD_S

SETPOINT_SUFFIX = "_SETPOINT"
"""A register whose name ends so carries the setpoint of its mode (docs/protocol.md)."""

RESPONSE_TICKS: float = 10.0
"""Time constant, in ticks, of the stand-in record's response to its setpoint."""


def stand_in_record(run: RunSpec) -> RunData:
    """A record shaped like ``run``'s (see the module docstring): its samples say nothing about a plant."""

    plan = run.plan()
    ticks = plan.record.tick + np.arange(plan.record.duration)
    setpoint = np.zeros(ticks.size)
    for step in plan.steps:
        if isinstance(step, Write):
            for name, value in step.values.items():
                if name.endswith(SETPOINT_SUFFIX):
                    setpoint[ticks >= step.tick] = float(value)
    response = np.empty_like(setpoint)
    level = setpoint[0] if setpoint.size else 0.0
    alpha = 1.0 / RESPONSE_TICKS
    for i, target in enumerate(setpoint):
        level += alpha * (target - level)
        response[i] = level
    events = [
        {"label": step.label, "tick": step.tick, "time_s": (step.tick - plan.record.tick) * TICK_PERIOD_S}
        for step in plan.steps
    ]
    return RunData(
        key=run.key,
        column=run.column,
        experiment=run.experiment.name,
        kind=run.experiment.kind,
        variant=run.variant,
        repeat=run.repeat,
        params=dict(run.params),
        status="completed",
        db_path=Path(f"{run.file_stem}.db"),
        samples={
            "time_s": (ticks - plan.record.tick) * TICK_PERIOD_S,
            "position_mm": response,
            "force_n": response.copy(),
            "pwm": np.zeros(ticks.size),
            "setpoint": setpoint,
            "mode": np.zeros(ticks.size),
        },
        events=events,
    )


def run_metric_names(
    run: RunSpec, label: str, deflection_delays_s: tuple[float, ...]
) -> frozenset[str] | None:
    """The metric names of ``run`` when a task's row calls it ``label``; None when its summary cannot be
    made of a stand-in record (the nominal run decides then)."""
    from bench.report.analysis import run_summary

    record = stand_in_record(run)
    summary = run_summary(record, ReportContext(deflection_delays_s=deflection_delays_s, kinds=KINDS))
    if "error" in summary:
        return None
    return frozenset(reduce.run_metrics(label, summary, record.time_s, record.pwm))


def metric_catalog(
    runs: Iterable[tuple[RunSpec, str]], deflection_delays_s: tuple[float, ...]
) -> Mapping[str, frozenset[str] | None]:
    """Run label -> its metric names (None: not known before it runs), for (run, label) pairs."""
    out: dict[str, frozenset[str] | None] = {}
    for run, label in runs:
        if label not in out:
            out[label] = run_metric_names(run, label, deflection_delays_s)
    return out
