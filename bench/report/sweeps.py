"""A sweep of steps read as the paper's table: every step's figures, their median and their worst case.

The paper reports one step per table and states neither its amplitude nor its direction (docs/paper.md,
Experiments). A single chosen step can pass while most steps fail, so Tables 1 and 2 are also measured over
a sweep (several amplitudes, both directions; one run each, every run from the same defined state). A
figure passes on the sweep's median; its worst case, the step furthest from the paper's value, is printed
beside it, over all steps and per direction (extending and retracting, loading and unloading: the cylinder
is not symmetric, so one direction must not hide the other). A step that never rises or never settles
within its record counts as infinitely slow: it moves the median and is the worst case, it is never
dropped; so does a step whose rod reached an end stop or left the soft limits (bench.report.limits) and one
whose run did not complete.

Pure functions on :class:`bench.report.runs.RunData`; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from bench.report.analysis import STEP_FIELDS, not_completed, quantity_of, run_stroke, step_of_run
from bench.report.kinds import KindCatalogue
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
    direction: int = 0
    """+1 when the step raises the setpoint (extends the rod, loads the force), -1 when it lowers it, 0 when
    unknown."""
    invalid: str = ""
    """Why the step's figures cannot stand although measured (an end stop, the soft limits); "" when they
    can."""

    @property
    def failed(self) -> str:
        """Why this step counts as never for every figure ("" when its figures stand)."""
        return self.invalid or (self.error if self.metrics is None else "")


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
    by_direction: Mapping[int, Mapping[str, SweepFigure]] = field(default_factory=dict)
    """+1 / -1 -> the figures over the steps of that direction (both present even when one has no step)."""


DIRECTIONS: tuple[int, ...] = (1, -1)
"""Both directions of a sweep, in the order the report shows them."""

DIRECTION_NAMES: dict[str, dict[int, str]] = {
    "position": {1: "extending", -1: "retracting"},
    "force": {1: "loading", -1: "unloading"},
}
"""What a raised (+1) or lowered (-1) setpoint does, per controlled quantity."""


def direction_name(quantity: str, direction: int) -> str:
    return DIRECTION_NAMES.get(quantity, {}).get(direction, "up" if direction > 0 else "down")


def _value(step: SweepStep, field: str) -> float:
    """A step's figure, +inf when it never happened (not risen, not settled, not measurable, not a valid
    response: an end stop, the soft limits, a run that did not complete)."""
    if step.metrics is None or step.invalid:
        return math.inf
    value = float(getattr(step.metrics, field))
    return value if math.isfinite(value) else math.inf


def _direction(run: RunData) -> int:
    """+1 / -1 from the recorded setpoint (first and last sample), else from the sign of the swept step."""
    if run.setpoint.size >= 2 and run.setpoint[-1] != run.setpoint[0]:
        return 1 if run.setpoint[-1] > run.setpoint[0] else -1
    for key, value in run.params.items():
        if key.startswith("step") and isinstance(value, int | float) and value:
            return 1 if value > 0 else -1
    return 0


def _figures(steps: Sequence[SweepStep], paper: Mapping[str, float]) -> dict[str, SweepFigure]:
    labels = [s.label for s in steps]
    return {f: sweep_figure(f, labels, [_value(s, f) for s in steps], paper.get(f)) for f in STEP_FIELDS}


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
    runs: Sequence[RunData], experiment: str | None, paper: Mapping[str, float], kinds: KindCatalogue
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
            way = _direction(r)
            stroke = run_stroke(r) if r.time_s.size else None
            invalid = stroke.reason() if stroke is not None and not stroke.ok else ""
            if not r.completed or r.time_s.size == 0:
                steps.append(SweepStep(label, math.nan, math.nan, None, not_completed(r), way, invalid))
                continue
            try:
                m = step_of_run(r, quantity_of(r, kinds))
            except MetricError as exc:
                steps.append(SweepStep(label, math.nan, math.nan, None, str(exc), way, invalid))
                continue
            steps.append(SweepStep(label, m.initial, m.reference, m, "", way, invalid))
        # a step whose direction is unknown (no samples) is missing from both directions' figures
        by_direction = {d: _figures([s for s in steps if s.direction in (d, 0)], paper) for d in DIRECTIONS}
        out[column] = SweepSummary(column, experiment, tuple(steps), _figures(steps, paper), by_direction)
    return out
