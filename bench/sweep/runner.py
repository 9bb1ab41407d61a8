"""The sweep workflow: run the nominal campaign, create (or reopen) the sweep directory, hand every task not
yet done to an executor, retry an attempt that may end otherwise, write the rows, and leave the report to
:mod:`bench.sweep.report`.

Before anything is written the base campaign runs once unvaried, on this machine, exactly as a task (the
nominal run): it proves the campaign runs, tells the firmware version the board reports (part of every task
id) and names the metrics a task gives, against which the criteria are checked; its figures are the
reference the report shows. A resumed sweep recomputes its tasks from the directory's own copies of the
files and skips every task whose id has a row; it refuses to resume under other code (the rows would not
compare).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.sweep.errors import NominalRunFailed, SweepError
from bench.sweep.executors import Executor
from bench.sweep.layout import SweepDir, utc_now
from bench.sweep.rows import STATUS_COMPLETED, STATUSES, make_row
from bench.sweep.spec import SweepSpec
from bench.sweep.tasks import (
    CAMPAIGN_REFUSED,
    DEFAULT_BUILDS,
    TaskResult,
    build_tasks,
    code_version,
    nominal_task,
    run_task,
)
from bench.sweep.units import fmt

FLUSH_S: float = 10.0
"""Rows are written at least this often (wall time) even when a batch is not full."""

Progress = Callable[[Mapping[str, Any], int, int], None]
"""Called with (the row just recorded, rows recorded in all, tasks in all)."""


@dataclass
class SweepOutcome:
    """What one run (or resume) of a sweep did."""

    directory: SweepDir
    tasks: int
    skipped: int
    """Tasks that already had a row."""
    recorded: int
    """Rows written now."""
    statuses: dict[str, int]
    passed: int
    device_s: float
    wall_s: float
    executor: str
    warnings: list[str] = field(default_factory=list)

    @property
    def device_s_per_wall_s(self) -> float:
        return self.device_s / self.wall_s if self.wall_s > 0 else math.nan


def manifest_builds(manifest: Mapping[str, Any]) -> tuple[str, str]:
    """The (firmware, plant implementation) a sweep's tasks run, from its manifest (a sweep made before
    they were recorded ran the defaults)."""
    firmware, plant_impl = DEFAULT_BUILDS
    return (str(manifest.get("firmware", firmware)), str(manifest.get("plant_impl", plant_impl)))


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _check_metric_names(spec: SweepSpec, metrics: Sequence[str]) -> None:
    known = set(metrics)
    wanted = [(f"criterion[{i}].metric", c.metric) for i, c in enumerate(spec.criteria)]
    wanted += [(f"report.pareto[{i}]", m) for i, m in enumerate(spec.pareto)]
    for key, metric in wanted:
        if metric not in known:
            run = metric.split(".", 1)[0].split("[", 1)[0]
            same_run = sorted(m for m in known if m.startswith(run))
            raise SweepError(
                spec.path,
                key,
                f"the nominal run has no metric {metric!r}; it has {', '.join(same_run or sorted(known))}",
            )


def nominal_run(spec: SweepSpec, builds: tuple[str, str] = DEFAULT_BUILDS) -> TaskResult:
    """The base campaign, unvaried, in this process, on the emulator ``builds`` (see the module
    docstring)."""
    # the sweep's timeout is for its tasks (a test may set it too short on purpose): the nominal run gets
    # at least the default
    timeout_s = max(spec.timeout_s, spec.default_timeout_s)
    result = run_task(nominal_task(spec, code_version(), timeout_s, builds))
    if result.status != STATUS_COMPLETED:
        if result.reason.startswith(CAMPAIGN_REFUSED):
            raise SweepError(spec.path, "sweep.campaign", f"the nominal campaign is refused: {result.reason}")
        raise NominalRunFailed(
            f"the nominal campaign (the base campaign on column {spec.column!r}, nothing varied) did not "
            f"complete: {result.reason}"
        )
    _check_metric_names(spec, sorted(result.metrics))
    return result


def nominal_criteria(spec: SweepSpec, metrics: Mapping[str, float]) -> list[dict[str, Any]]:
    """Each criterion on the nominal run's metrics: its label, the value and whether it holds."""
    out = []
    for c in spec.criteria:
        value = metrics.get(c.metric)
        out.append(
            {
                "criterion": c.label,
                "bound": c.bound,
                "metric": c.metric,
                "value": None if value is None else _finite_or_none(value),
                "holds": c.holds(value),
            }
        )
    return out


def nominal_verdict(nominal: Mapping[str, Any]) -> str | None:
    """The warning a sweep whose nominal point fails its own criteria opens with (None when it passes):
    every criterion that does not hold, with the nominal value (from the manifest's ``nominal``)."""
    if nominal.get("passed", True):
        return None
    missed = [
        f"{c['metric']} = {fmt(c['metric'], c['value'])} (required {c['bound']})"
        for c in nominal.get("criteria", [])
        if not c["holds"]
    ]
    missed += [f for f in nominal.get("failed_criteria", []) if ": no fault" in f]
    return (
        "The base campaign, nothing varied, gives "
        + "; ".join(missed)
        + ". Every pass rate is measured against criteria the unvaried plant does not meet."
    )


def prepare(spec: SweepSpec, out: Path, builds: tuple[str, str] = DEFAULT_BUILDS) -> SweepDir:
    """Run the nominal campaign, then create the sweep directory ``out`` (refused if it holds a sweep);
    ``builds``: the firmware and plant implementation every task's emulators run (kept in the manifest, so
    that a resume runs the same)."""
    SweepDir.check_free(out)
    nominal = nominal_run(spec, builds)
    manifest = {
        "name": spec.name,
        "description": spec.description,
        "source": str(spec.path.resolve()),
        "sha256": spec.sha256,
        "campaign_source": str(spec.campaign_path.resolve()),
        "campaign_sha256": spec.campaign_sha256,
        "code_version": nominal.code_version,
        "firmware_version": nominal.firmware_version,
        "firmware": builds[0],
        "plant_impl": builds[1],
        "created_at": utc_now(),
        "tasks": spec.tasks,
        "points": spec.points,
        "max_tasks": spec.max_tasks,
        "params": [[p.name, p.dtype] for p in spec.parameters],
        "metrics": sorted(nominal.metrics),
        "nominal": {
            "params": {name: value for name, value in nominal.params},
            "metrics": {k: _finite_or_none(v) for k, v in sorted(nominal.metrics.items())},
            "passed": nominal.passed,
            "failed_criteria": list(nominal.failed_criteria),
            "criteria": nominal_criteria(spec, nominal.metrics),
            "device_s": nominal.device_s,
            "wall_s": nominal.wall_s,
        },
        "sessions": [],
    }
    return SweepDir.create(out, spec, manifest)


def run_sweep(
    directory: SweepDir,
    make_executor: Callable[[], Executor],
    progress: Progress | None = None,
) -> SweepOutcome:
    """Run every task of the sweep in ``directory`` that has no row yet (see the module docstring)."""
    from bench.sweep.store import RowStore  # pyarrow: the sweep extra

    spec = directory.load_spec()
    manifest = directory.manifest()
    code = code_version()
    if code != manifest["code_version"]:
        raise SweepError(
            directory.root,
            "",
            f"the sweep ran under code {manifest['code_version']} and this is {code}: its rows would not "
            "compare with new ones; start a new sweep (sweep run)",
        )
    tasks = build_tasks(spec, code, manifest["firmware_version"], manifest_builds(manifest))
    store = RowStore.open(directory.root, dict(manifest["params"]), manifest["metrics"])
    done = store.done_ids()
    todo = [t for t in tasks if t.task_id not in done]
    statuses = dict.fromkeys(STATUSES, 0)
    recorded = passed = 0
    device_s = 0.0
    wall0 = time.monotonic()
    executor = make_executor()
    session = {"started_at": utc_now(), "executor": executor.description, "tasks_to_run": len(todo)}
    manifest["sessions"] = [*manifest.get("sessions", []), session]
    directory.write_manifest(manifest)
    history: dict[str, list[TaskResult]] = {}
    batch: list[dict[str, Any]] = []
    last_flush = time.monotonic()
    try:
        for task in todo:
            executor.submit(task, 1)
        while executor.pending:
            task, result = executor.next_done()
            attempts = history.setdefault(task.task_id, [])
            attempts.append(result)
            if result.status != STATUS_COMPLETED and result.retryable and len(attempts) <= spec.retries:
                executor.submit(task, len(attempts) + 1)
                continue
            del history[task.task_id]
            if result.traces is not None:
                store.write_trace(task.task_id, result.traces)
            row = make_row(attempts)
            batch.append(row)
            recorded += 1
            statuses[row["status"]] += 1
            passed += bool(row["passed"])
            device_s += row["device_s"]
            if len(batch) >= spec.batch_rows or time.monotonic() - last_flush >= FLUSH_S:
                store.write(batch)
                batch, last_flush = [], time.monotonic()
            if progress is not None:
                progress(row, len(done) + recorded, len(tasks))
    finally:
        if batch:  # an interrupted sweep keeps every row it has (a SIGKILL loses at most one batch)
            store.write(batch)
        executor.close()
    session.update({"finished_at": utc_now(), "rows_written": recorded})
    directory.write_manifest(manifest)
    return SweepOutcome(
        directory=directory,
        tasks=len(tasks),
        skipped=len(tasks) - len(todo),
        recorded=recorded,
        statuses=statuses,
        passed=passed,
        device_s=device_s,
        wall_s=time.monotonic() - wall0,
        executor=executor.description,
        warnings=list(executor.warnings),
    )
