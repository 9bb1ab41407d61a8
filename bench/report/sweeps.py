"""A sweep of steps read as the paper's table: every step's figures, their median and their worst case.

The paper reports one step per table and states neither its amplitude nor its direction (docs/paper.md,
Experiments). A single chosen step can pass while most steps fail, so Tables 1 and 2 are also measured over
a sweep (several amplitudes, both directions; one run each, every run from the same defined state). A
figure passes on the sweep's median; its worst case, the step furthest from the paper's value, is printed
beside it. A step that never rises or never settles within its record counts as infinitely slow: it moves
the median and is the worst case, it is never dropped.

Pure functions on :class:`bench.report.runs.RunData`; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from bench.report.analysis import STEP_FIELDS, step_of_run
from bench.report.metrics import MetricError, StepMetrics
from bench.report.runs import RunData

TIMED_FIELDS: tuple[str, ...] = ("rise_s", "settling_s")
"""Figures compared with the paper's value as a relative deviation (their worst case: the furthest)."""


@dataclass(frozen=True)
class SweepStep:
    """One run of the sweep: its label (the swept value), the step it made and its figures."""

    label: str
    start: float
    target: float
    metrics: StepMetrics | None
    """None when the run's step could not be measured (``error`` says why)."""
    error: str = ""


@dataclass(frozen=True)
class SweepFigure:
    """One figure over the sweep: its median, and its worst case against the paper's value."""

    field: str
    median: float
    """Median over the steps; a step that never rose or settled counts as +inf."""
    worst: float
    """The step's value furthest from the paper's (rise, settling) or the largest (e_ss, overshoot)."""
    worst_step: str
    """Label of that step."""
    values: tuple[float, ...]


@dataclass(frozen=True)
class SweepSummary:
    """The sweep of one column: every step, and each figure's median and worst case."""

    column: str
    experiment: str
    steps: tuple[SweepStep, ...]
    figures: Mapping[str, SweepFigure]


def _value(metrics: StepMetrics | None, field: str) -> float:
    """A step's figure, +inf when it never happened (not risen, not settled, not measurable)."""
    if metrics is None:
        return math.inf
    value = float(getattr(metrics, field))
    return value if math.isfinite(value) else math.inf


def sweep_figure(
    field: str, labels: Sequence[str], values: Sequence[float], paper: float | None
) -> SweepFigure:
    """Median and worst case of ``values`` (one per step, +inf for a step that never got there).

    For rise and settling time the worst case is the value furthest from ``paper`` in relative terms
    (too fast misses as much as too slow); for the others the largest.
    """
    if not values:
        return SweepFigure(field, math.nan, math.nan, "", ())
    arr = np.asarray(values, dtype=float)
    distance = np.abs(arr - paper) / abs(paper) if field in TIMED_FIELDS and paper else arr
    k = int(np.argmax(distance))
    return SweepFigure(field, float(np.median(arr)), float(arr[k]), labels[k], tuple(float(v) for v in arr))


def summarize_sweep(
    runs: Sequence[RunData], experiment: str | None, paper: Mapping[str, float]
) -> dict[str, SweepSummary]:
    """Per column, the sweep ``experiment``'s steps (in file order) with the median and worst case of every
    figure; ``paper`` holds the paper's experiment values the worst cases are measured against."""
    out: dict[str, SweepSummary] = {}
    if experiment is None:
        return out
    for column in dict.fromkeys(r.column for r in runs if r.experiment == experiment):
        chosen = [r for r in runs if r.experiment == experiment and r.column == column]
        steps: list[SweepStep] = []
        for r in chosen:
            label = r.variant or r.key
            if not r.completed or r.time_s.size == 0:
                steps.append(SweepStep(label, math.nan, math.nan, None, f"run {r.status}"))
                continue
            try:
                m = step_of_run(r)
            except MetricError as exc:
                steps.append(SweepStep(label, math.nan, math.nan, None, str(exc)))
                continue
            steps.append(SweepStep(label, m.initial, m.reference, m))
        labels = [s.label for s in steps]
        figures = {
            f: sweep_figure(f, labels, [_value(s.metrics, f) for s in steps], paper.get(f))
            for f in STEP_FIELDS
        }
        out[column] = SweepSummary(column, experiment, tuple(steps), figures)
    return out
