"""The global search: scipy's differential evolution over the unit cube, its evaluations on the sweep
executors, every evaluation kept in the output folder so that a stopped fit resumes.

Differential evolution with ``updating="deferred"`` evaluates one generation at a time through
``workers`` (a map): here a map that hands each candidate to an executor of :mod:`bench.sweep.executors`
(a process pool by default, a Dask cluster with ``--scheduler``) and returns the losses in order. The
search is seeded, so it is deterministic: the same seed asks for the same candidates in the same order.
That is what makes it resumable: every evaluation is appended to ``evaluations.jsonl`` as it comes back,
and a resumed fit replays the search, answering the candidates it has already evaluated from that file
and evaluating only the new ones. ``state.json`` holds the settings (a resume refuses other settings) and
the progress.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from bench.errors import BenchError
from bench.fit.space import Space
from bench.sweep.executors import Executor

EVALUATIONS = "evaluations.jsonl"
STATE = "state.json"
MIN_POPULATION = 5
FAILED_LOSS = 1e4
"""Loss of a candidate whose evaluation raised (the plant refused its parameters, a worker died)."""


@dataclass(frozen=True)
class SearchSettings:
    """Differential evolution's settings (scipy's names); ``budget`` caps the evaluations."""

    seed: int = 1
    popsize: int = 2
    """Population = popsize x dimensions (scipy's multiplier)."""
    maxiter: int = 30
    mutation: tuple[float, float] = (0.5, 1.0)
    recombination: float = 0.7
    init: str = "sobol"
    budget: int | None = None
    """Stop after this many evaluations (None: maxiter decides)."""

    def population(self, dimensions: int) -> int:
        """popsize x dimensions, at least 5 (what differential evolution needs)."""
        return max(MIN_POPULATION, self.popsize * dimensions)

    def evaluations(self, dimensions: int) -> int:
        """Most evaluations the search can take: the initial population and maxiter generations."""
        n = self.population(dimensions) * (self.maxiter + 1)
        return n if self.budget is None else min(n, self.budget)


def candidate_key(x: Sequence[float]) -> str:
    """A candidate's identity: the exact repr of its coordinates (JSON round-trips floats exactly)."""
    return json.dumps([float(v) for v in x])


@dataclass
class Record:
    """One evaluation: its coordinates, loss and figures (the target's ``as_dict``), and when it ran."""

    x: list[float]
    loss: float
    result: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0
    index: int = 0


class Journal:
    """``evaluations.jsonl`` of an output folder: read on open, appended as evaluations come back."""

    def __init__(self, folder: Path) -> None:
        self.path = folder / EVALUATIONS
        self.records: dict[str, Record] = {}
        if self.path.exists():
            for line in self.path.read_text(encoding="utf-8").splitlines():
                if not line.strip():
                    continue
                try:
                    data = json.loads(line)
                except json.JSONDecodeError:  # a line cut short by a kill: evaluated again
                    continue
                rec = Record(**data)
                self.records[candidate_key(rec.x)] = rec

    def add(self, record: Record) -> None:
        record.index = len(self.records)
        self.records[candidate_key(record.x)] = record
        with self.path.open("a", encoding="utf-8") as fh:
            fh.write(json.dumps(asdict(record), default=str) + "\n")

    def best(self) -> Record | None:
        finite = [r for r in self.records.values() if math.isfinite(r.loss)]
        return min(finite, key=lambda r: r.loss) if finite else None


Submit = Callable[[list[list[float]], list[float], Callable[[Record], None]], list[Record]]
"""Evaluates candidates (unit coordinates; each with the loss bound past which its evaluation may stop),
hands each record to the callback as it comes back (the journal keeps it at once, so a fit stopped in the
middle of a generation keeps what that generation evaluated) and returns them in the candidates' order."""


class StopSearch(Exception):
    """The budget is spent: the search stops with what it has."""


class EvaluationBroke(BenchError):
    """An evaluation did not return (its function raised, its worker died): a fault of the bench or of
    its workers, not a property of the candidate, so the fit stops instead of scoring it."""


class EvaluationMap:
    """The ``workers`` map differential evolution calls once per generation: cached candidates from the
    journal, new ones through ``submit``; counts evaluations and enforces the budget.

    It mirrors the population's losses: with ``updating="deferred"`` scipy evaluates the initial
    population, then each generation's trials in population order, trial i replacing member i only if it
    is better. So trial i may stop its evaluation as soon as its loss passes member i's (a lower bound then
    decides the same), which is the bound handed to ``submit``; the initial population is evaluated whole.
    The same search asks the same questions with the same bounds, so a resumed fit stays the same fit."""

    def __init__(self, journal: Journal, submit: Submit, budget: int | None, progress: Callable[[str], None]):
        self.journal = journal
        self.submit = submit
        self.budget = budget
        self.progress = progress
        self.calls = 0
        self.started = time.perf_counter()
        self.generation = 0
        self.population: list[float] | None = None

    def __call__(self, func: Callable[[Any], float], population: Iterable[Any]) -> list[float]:
        xs = [list(map(float, x)) for x in population]
        first = self.population is None or len(self.population) != len(xs)
        bounds = {candidate_key(x): math.inf if first else self.population[i] for i, x in enumerate(xs)}
        todo = list(
            {candidate_key(x): x for x in xs if candidate_key(x) not in self.journal.records}.values()
        )
        if self.budget is not None:
            room = self.budget - len(self.journal.records)
            if room <= 0 and todo:
                raise StopSearch
            todo = todo[: max(0, room)]
        if todo:
            self.submit(todo, [bounds[candidate_key(x)] for x in todo], self.journal.add)
        self.calls += len(xs)
        losses = []
        for x in xs:
            record = self.journal.records.get(candidate_key(x))
            losses.append(record.loss if record is not None else FAILED_LOSS)
        # scipy's bookkeeping (DifferentialEvolutionSolver.__next__, "deferred"): a trial no worse than its
        # member replaces it, then the best member is swapped to the front (_promote_lowest_energy)
        if first or self.population is None:
            pop = list(losses)
        else:
            pop = [t if t <= o else o for t, o in zip(losses, self.population, strict=True)]
        lowest = int(np.argmin(pop))
        pop[0], pop[lowest] = pop[lowest], pop[0]
        self.population = pop
        best = self.journal.best()
        self.generation += 1
        elapsed = time.perf_counter() - self.started
        self.progress(
            f"generation {self.generation}: {len(todo)} evaluated, {len(xs) - len(todo)} from the journal, "
            f"{len(self.journal.records)} in all; best loss {best.loss if best else math.nan:.4g}; "
            f"{elapsed / 60:.1f} min"
        )
        return losses


def settings_digest(space: Space, settings: SearchSettings, target: str) -> str:
    """What a resumed fit must share with the one it resumes (space, settings, target)."""
    text = json.dumps(
        {
            "dimensions": [asdict(d) for d in space.dimensions],
            "base": space.base,
            "settings": {k: v for k, v in asdict(settings).items() if k != "budget"},
            "target": target,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()


def search(
    space: Space,
    settings: SearchSettings,
    journal: Journal,
    submit: Submit,
    *,
    x0: Sequence[float] | None = None,
    progress: Callable[[str], None] = print,
) -> Record | None:
    """Differential evolution over ``space`` (module docstring); the best record found."""
    n = len(space.dimensions)
    mapper = EvaluationMap(journal, submit, settings.budget, progress)
    init: Any = settings.init
    if x0 is not None or settings.population(n) != settings.popsize * n:
        # the population's first member is the start (the base plant); the rest as settings.init draws
        rng = np.random.default_rng(settings.seed)
        pop = (
            qmc.Sobol(d=n, seed=rng).random(settings.population(n))
            if settings.init == "sobol"
            else rng.random((settings.population(n), n))
        )
        if x0 is not None:
            pop[0] = np.clip(np.asarray(x0, dtype=float), 0.0, 1.0)
        init = pop
    try:
        differential_evolution(
            _never_called,
            bounds=[(0.0, 1.0)] * n,
            popsize=settings.popsize,
            maxiter=settings.maxiter,
            mutation=settings.mutation,
            recombination=settings.recombination,
            init=init,
            seed=settings.seed,
            polish=False,
            tol=0.0,
            atol=0.0,
            updating="deferred",
            workers=mapper,
        )
    except StopSearch:
        progress(f"budget of {settings.budget} evaluations spent")
    return journal.best()


def _never_called(x: Any) -> float:  # the map evaluates; differential_evolution needs a callable
    raise AssertionError("evaluations go through the workers map")


# --- the executors ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class FitTask:
    """What a worker needs for one evaluation: the target's recipe, the candidate's parameter tables, and
    the fields an executor's failure record reads (task_id, index, seed, params, code_version)."""

    task_id: str
    index: int
    target: tuple[str, str]
    overrides: dict[str, Any]
    x: tuple[float, ...]
    held_out: bool = False
    bound: float = math.inf
    seed: int = 0
    params: tuple[tuple[str, Any], ...] = ()
    code_version: str = ""


def executor_submit(
    executor: Executor, space: Space, target: tuple[str, str], function: Callable[..., Any]
) -> Submit:
    """A :data:`Submit` that runs each candidate as a :class:`FitTask` on ``executor`` through ``function``
    (a module-level ``(task, attempt) -> dict`` the worker can import)."""
    counter = [0]

    def submit(xs: list[list[float]], bounds: list[float], keep: Callable[[Record], None]) -> list[Record]:
        tasks = {}
        for x, bound in zip(xs, bounds, strict=True):
            counter[0] += 1
            task = FitTask(
                f"eval-{counter[0]}", counter[0], target, space.overrides(x), tuple(x), bound=bound
            )
            tasks[task.task_id] = (task, x)
            executor.submit(task, 1)
        done: dict[str, Record] = {}
        while len(done) < len(tasks):
            task, result = executor.next_done()
            x = tasks[task.task_id][1]
            if isinstance(result, dict):
                record = Record(x, float(result.get("loss", FAILED_LOSS)), result, result.get("wall_s", 0.0))
            else:  # the executor's failure record: the function raised or its process died
                reason = getattr(result, "reason", repr(result))
                # a candidate the plant refuses or whose replay fails is a dict with its failures; this is
                # the bench itself failing (a bug, a dead worker), and scoring it would teach the search
                # that every candidate is bad: nothing of it is kept, the fit resumes once it is fixed
                raise EvaluationBroke(
                    f"evaluation {task.task_id} did not return ({reason}): the fit stopped, its journal "
                    "keeps every evaluation that did; fix the cause, then fit-plant resume DIR"
                )
            done[task.task_id] = record
            keep(record)
        return [done[t] for t in tasks]

    return submit
