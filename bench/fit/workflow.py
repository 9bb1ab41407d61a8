"""``pneumo-bench fit-plant`` as a library call: search, then measure the result, rank the parameters and
write the plant file and the fit report.

A fit's folder holds everything it needs to resume and everything it produced:

- ``state.json``: the target's recipe, the search space, the search settings and the progress;
- ``evaluations.jsonl``: every evaluation (coordinates, loss, figures), appended as they come back;
- ``plant.toml``: the best plant as a complete ``--plant-params`` file (the emulator takes it as is);
- ``fit_report.md`` and ``fit_report.json``: the figures of the best plant, fitted and held out, its
  parameters against their ranges, the sensitivity ranking and the Pareto front of the fitted groups.

After the search the best candidate is evaluated once more with the held-out figures (the paper target's
Table 2 sweep, Figure 13, Figure 17), and a local sample around it (:func:`bench.fit.sensitivity.local_box`,
+-:data:`SENSITIVITY_BOX` of each value, :data:`SENSITIVITY_POINTS_PER_DIMENSION` points per moved
parameter) gives the ranking: which parameters the figures determine there and which they leave free.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from bench.errors import UsageError
from bench.fit import report as fit_report
from bench.fit.optimise import (
    STATE,
    FitTask,
    Journal,
    Record,
    SearchSettings,
    executor_submit,
    search,
    settings_digest,
)
from bench.fit.sensitivity import Sensitivity, local_box, rank
from bench.fit.space import Dimension, Space, physical_dimensions
from bench.fit.tasks import SENSITIVITY_THRESHOLDS, evaluate_task
from bench.sweep.executors import DaskCluster, Executor, LocalPool
from emulator import plant_param_defaults, save_plant_params

PLANT_FILE = "plant.toml"
SENSITIVITY_BOX = 0.1
"""The local sample's half-width, as a fraction of each parameter's value (10 %)."""
SENSITIVITY_POINTS_PER_DIMENSION = 4

Progress = Callable[[str], None]


@dataclass
class FitOptions:
    """What ``fit-plant`` is told: the target's recipe, the space (moved names or all, the arrangements the
    choice may take, a base parameter file's tables), the search settings, where to write, how to run."""

    target: tuple[str, str]
    out: Path
    names: Sequence[str] | None = None
    layouts: Sequence[str] | None = None
    narrow: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    base: Mapping[str, Any] = field(default_factory=dict)
    settings: SearchSettings = field(default_factory=SearchSettings)
    workers: int | None = None
    scheduler: str | None = None
    start_from_base: bool = True
    sensitivity: bool = True


@dataclass
class FitResult:
    """What a fit produced (paths) and its headline figures."""

    out: Path
    plant_file: Path
    report_md: Path
    report_json: Path
    best: Record
    evaluations: int
    wall_s: float


def make_executor(workers: int | None, scheduler: str | None) -> Executor:
    """A process pool of ``workers`` (default: the cores), or the Dask cluster at ``scheduler``."""
    if scheduler:
        return DaskCluster(scheduler, function=evaluate_task)
    return LocalPool(workers, function=evaluate_task)


def _space(options: FitOptions) -> Space:
    dims = physical_dimensions(options.names, layouts=options.layouts, narrow=options.narrow)
    return Space(tuple(dims), dict(options.base))


def _write_state(out: Path, state: Mapping[str, Any]) -> None:
    tmp = out / (STATE + ".tmp")
    tmp.write_text(json.dumps(state, indent=2, default=str) + "\n", encoding="utf-8")
    tmp.replace(out / STATE)


def _state(options: FitOptions, space: Space, digest: str) -> dict[str, Any]:
    return {
        "target": list(options.target),
        "space": {
            "dimensions": [asdict(d) for d in space.dimensions],
            "base": space.base,
        },
        "settings": asdict(options.settings),
        "digest": digest,
        "start_from_base": options.start_from_base,
        "sensitivity": options.sensitivity,
    }


def load_state(out: Path) -> tuple[FitOptions, Space]:
    """The options and space of the fit in ``out`` (to resume it)."""
    path = out / STATE
    if not path.is_file():
        raise UsageError(f"{out} holds no fit ({STATE} is missing)")
    state = json.loads(path.read_text(encoding="utf-8"))
    dims = tuple(
        Dimension(
            d["name"], d["low"], d["high"], d["scale"], tuple(d.get("choices", ())), d.get("source", "")
        )
        for d in state["space"]["dimensions"]
    )
    space = Space(dims, state["space"]["base"])
    s = dict(state["settings"])
    s["mutation"] = tuple(s["mutation"])
    options = FitOptions(
        target=(state["target"][0], state["target"][1]),
        out=out,
        settings=SearchSettings(**s),
        start_from_base=state.get("start_from_base", True),
        sensitivity=state.get("sensitivity", True),
    )
    return options, space


def run_fit(
    options: FitOptions, progress: Progress = print, *, resume: bool = False, space: Space | None = None
) -> FitResult:
    """Search, measure the best candidate (with the held-out figures), rank, write (module docstring)."""

    t0 = time.perf_counter()
    out = options.out
    space = space or _space(options)
    digest = settings_digest(space, options.settings, json.dumps(options.target))
    if resume:
        previous = json.loads((out / STATE).read_text(encoding="utf-8"))
        if previous.get("digest") != digest:
            raise UsageError(f"{out} holds a fit with other settings: resume it with its own")
    elif (out / STATE).exists():
        raise UsageError(
            f"{out} already holds a fit: resume it (fit-plant resume {out}) or choose another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    state = _state(options, space, digest)
    _write_state(out, state)
    journal = Journal(out)
    from_journal = len(journal.records)
    n = len(space.dimensions)
    progress(
        f"fit-plant: {n} parameters, population {options.settings.population(n)}, at most "
        f"{options.settings.evaluations(n)} evaluations; {len(journal.records)} already in {out}"
    )
    defaults = plant_param_defaults("nonlinear")
    x0 = space.unit_of(space.base, defaults) if options.start_from_base else None
    with make_executor(options.workers, options.scheduler) as executor:
        progress(f"evaluations run on: {executor.description}")
        submit = executor_submit(executor, space, options.target, evaluate_task)
        best = search(space, options.settings, journal, submit, x0=x0, progress=progress)
        if best is None:
            raise UsageError("no evaluation finished")
        searched = len(journal.records)
        progress(
            f"best loss {best.loss:.4g} after {searched} evaluations; measuring it with the held-out figures"
        )
        final = _evaluate_one(executor, space, options.target, best.x, held_out=True)
        ranking: list[Any] = []
        if options.sensitivity:
            ranking = _sensitivity(executor, space, options.target, best.x, progress)
    wall = time.perf_counter() - t0
    overrides = space.overrides(best.x)
    plant_file = out / PLANT_FILE
    header = (
        f"The plant fitted by pneumo-bench fit-plant ({options.target[0]} target): loss {best.loss:.4g} "
        f"after {searched} evaluations (seed {options.settings.seed}); the fit's report: fit_report.md "
        "beside this file."
    )
    save_plant_params(str(plant_file), "nonlinear", overrides, header)
    state.update({"evaluations": searched, "best_loss": best.loss, "wall_s": wall, "done": True})
    _write_state(out, state)
    md, js = fit_report.write(
        out,
        target=options.target,
        space=space,
        best=best,
        final=final,
        ranking=ranking,
        journal=journal,
        settings=options.settings,
        wall_s=wall,
        plant_file=plant_file,
        from_journal=from_journal,
    )
    return FitResult(out, plant_file, md, js, best, searched, wall)


def _evaluate_one(
    executor: Executor, space: Space, target: tuple[str, str], x: Sequence[float], *, held_out: bool
) -> dict[str, Any]:
    task = FitTask("final", 0, target, space.overrides(x), tuple(x), held_out=held_out)
    executor.submit(task, 1)
    _, result = executor.next_done()
    if not isinstance(result, dict):
        return {"loss": math.inf, "figures": [], "failures": [getattr(result, "reason", repr(result))]}
    return result


def _sensitivity(
    executor: Executor, space: Space, target: tuple[str, str], x: Sequence[float], progress: Progress
) -> list[Any]:
    """The ranking from a local sample around ``x`` (module docstring)."""
    numeric = [d for d in space.dimensions if d.scale != "choice"]
    center = {d.name: d.value(u) for d, u in zip(space.dimensions, x, strict=True) if d.scale != "choice"}
    bounds = {d.name: (d.low, d.high) for d in numeric}
    n = max(8, SENSITIVITY_POINTS_PER_DIMENSION * len(numeric))
    points = local_box(center, SENSITIVITY_BOX, n, seed=0, bounds=bounds)
    progress(f"sensitivity: {len(points)} points within +-{SENSITIVITY_BOX:.0%} of the best candidate")
    xs = [
        [d.unit(p[d.name]) if d.name in p else u for d, u in zip(space.dimensions, x, strict=True)]
        for p in points
    ]
    tasks = {}
    for i, xi in enumerate(xs):
        task = FitTask(f"sens-{i}", i, target, space.overrides(xi), tuple(xi))
        tasks[task.task_id] = i
        executor.submit(task, 1)
    losses = [math.nan] * len(xs)
    for _ in xs:
        task, result = executor.next_done()
        if isinstance(result, dict):
            losses[tasks[task.task_id]] = float(result.get("loss", math.nan))
    return rank(points, losses, threshold=SENSITIVITY_THRESHOLDS[target[0]])


def rebuild_report(out: Path) -> tuple[Path, Path]:
    """Write a finished fit's report again from its folder (its journal, state and the measurements the
    report holds: the best plant's held-out evaluation and the sensitivity ranking), e.g. after the report
    itself changed."""

    options, space = load_state(out)
    state = json.loads((out / STATE).read_text(encoding="utf-8"))
    report_json = out / fit_report.REPORT_JSON
    if not state.get("done") or not report_json.is_file():
        raise UsageError(f"{out} holds no finished fit (resume it first)")
    data = json.loads(report_json.read_text(encoding="utf-8"))
    journal = Journal(out)
    best = journal.best()
    if best is None:
        raise UsageError(f"{out}: its journal holds no evaluation")
    ranking = [Sensitivity(**row) for row in data.get("sensitivity", [])]
    return fit_report.write(
        out,
        target=options.target,
        space=space,
        best=best,
        final=data.get("final", {}),
        ranking=ranking,
        journal=journal,
        settings=options.settings,
        wall_s=float(data.get("wall_s", state.get("wall_s", 0.0))),
        plant_file=out / PLANT_FILE,
        from_journal=int(data.get("from_journal", 0)),
    )
