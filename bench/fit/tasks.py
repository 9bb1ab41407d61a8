"""What a worker process runs for one fit evaluation: the target rebuilt from its recipe (once per process),
the candidate evaluated, its result as plain data.

A target's recipe is (kind, argument): ``("paper", campaign file or "")`` or ``("recorded", the recording
spec's JSON)``; it travels with every task, so a worker needs nothing from the driver but the task.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

from emulator import check_plant_params

_TARGETS: dict[tuple[str, str], Any] = {}


def make_target(recipe: tuple[str, str]) -> Any:
    """The target of ``recipe`` (cached in this process)."""
    target = _TARGETS.get(recipe)
    if target is None:
        kind, argument = recipe
        if kind == "paper":
            from bench.fit.paper import PaperTarget

            target = PaperTarget(Path(argument) if argument else None)
        elif kind == "recorded":
            from bench.fit.recorded import RecordedTarget

            target = RecordedTarget.from_spec(json.loads(argument))
        else:
            raise ValueError(f"unknown fit target {kind!r}")
        _TARGETS[recipe] = target
    return target


SENSITIVITY_THRESHOLDS: dict[str, float] = {"paper": 1.0, "recorded": 0.01}
"""The loss change that makes a parameter "determined" (bench.fit.sensitivity), per target kind: the paper
target's 1 is one figure taken to its tolerance; the recorded target's 0.01 is a trace that moves by 1 %
of its spread (an NRMSE of 0.01: noiseless recordings tell that much apart)."""


def evaluate(
    recipe: tuple[str, str], overrides: dict[str, Any], held_out: bool = False, bound: float = math.inf
) -> dict[str, Any]:
    """One evaluation as plain data (``loss``, ``figures``, ``failures``, ``wall_s``, ...); a parameter set
    the plant refuses, or whose replay the board refuses, is a failed evaluation, not an exception (any
    other exception is the bench's own fault and stops the fit: bench.fit.optimise.EvaluationBroke)."""

    t0 = time.perf_counter()
    target = make_target(recipe)
    try:
        check_plant_params("nonlinear", overrides)
    except ValueError as exc:  # the emulator refuses the parameters (InvalidParameterError)
        from bench.fit.optimise import FAILED_LOSS

        return {"loss": FAILED_LOSS, "figures": [], "failures": [f"parameters refused: {exc}"], "wall_s": 0.0}
    from emulator.replay import ReplayError

    try:
        result = target.evaluate(overrides, held_out=held_out, bound=bound).as_dict()
    except ReplayError as exc:  # the emulated board refused what the candidate's runs asked of it
        from bench.fit.optimise import FAILED_LOSS

        wall = time.perf_counter() - t0
        return {"loss": FAILED_LOSS, "figures": [], "failures": [f"replay: {exc}"], "wall_s": wall}
    result["wall_s"] = time.perf_counter() - t0
    return result


def evaluate_task(task: Any, attempt: int) -> dict[str, Any]:
    """The executors' task function (:mod:`bench.sweep.executors`): a :class:`bench.fit.optimise.FitTask`."""
    return evaluate(task.target, task.overrides, task.held_out, task.bound)
