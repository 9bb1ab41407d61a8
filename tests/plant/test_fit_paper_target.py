"""The paper target evaluates a plant as the fit's workers do, and an evaluation that does not return stops
the fit instead of being scored.

Both guard against what happened once: a change of the report's functions' signatures made every
evaluation of ``fit-plant paper`` raise a TypeError, which the search scored as the worst loss, 771 times,
for the length of a fit session, with nothing said."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from bench.fit.optimise import EvaluationBroke, Journal, executor_submit
from bench.fit.space import Dimension, Space
from bench.fit.tasks import evaluate
from bench.sweep.executors import Executor, TaskResult, TaskSpec, executor_failure

FIT_FIGURES = (
    "Table 1 sweep rise median",
    "Table 1 sweep settling median",
    "Table 3 peak ks 0.5",
    "Table 3 peak ks 1",
    "Table 3 peak ks 2",
    "eq 6 velocity gain",
    "eq 6 velocity pole",
    "eq 7 DC gain",
    "eq 7 slow pole time constant",
)


def test_the_paper_target_measures_the_default_plant_as_a_worker_does() -> None:
    result = evaluate(("paper", ""), {})
    assert not [f for f in result["failures"] if f.startswith(("executor", "replay"))], result["failures"]
    values = {f["name"]: float(f["value"]) for f in result["figures"]}
    for name in FIT_FIGURES:  # each stage's figures are measured, not missing
        assert math.isfinite(values[name]), (name, values)
    assert math.isfinite(result["loss"]) and result["loss"] > 0


class _BrokenExecutor(Executor):
    """Every attempt ends as the pool reports a function that raised."""

    def __init__(self) -> None:
        self.workers = 1
        self.description = "broken"
        self.warnings: list[str] = []
        self._queue: list[tuple[TaskSpec, int]] = []

    def submit(self, task: TaskSpec, attempt: int) -> None:
        self._queue.append((task, attempt))

    def next_done(self) -> tuple[TaskSpec, TaskResult]:
        task, attempt = self._queue.pop(0)
        return task, executor_failure(task, attempt, TypeError("f() missing 1 required argument"))

    @property
    def pending(self) -> int:
        return len(self._queue)

    def close(self) -> None:
        self._queue.clear()


def test_an_evaluation_that_raises_stops_the_fit_and_is_not_journaled(tmp_path: Path) -> None:
    space = Space((Dimension("friction.static_n", 2.0, 8.0),), {})
    journal = Journal(tmp_path)
    submit = executor_submit(_BrokenExecutor(), space, ("paper", ""), evaluate)
    with pytest.raises(EvaluationBroke, match="TypeError: f\\(\\) missing 1 required argument"):
        submit([[0.2], [0.6]], [math.inf, math.inf], journal.add)
    assert journal.records == {}
    assert not (tmp_path / "evaluations.jsonl").exists() or not (tmp_path / "evaluations.jsonl").read_text()
