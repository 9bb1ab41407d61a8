"""A task: one lockstep campaign of one parameter set on the built-in emulator, and the worker function that
runs one attempt of it and reduces it to the row's content.

A task is plain data (picklable, the same on a process pool and on a Dask worker). Its id hashes what
decides its result: the campaign it runs (parameter values and seed included), the criteria, the trace
policy, the code version (the package version and a hash of the bench, protocol and emulator sources, the
Python firmware among them), the firmware version the emulated board reports and the builds the emulator
runs (``--firmware`` and ``--plant-impl``: the C plant agrees with the Python one within an encoder count,
not bit for bit). Resume skips a task whose id has a row.

The worker (:func:`run_task`) never raises for a task's own failure: a campaign or gain design the loader
refuses, a run that fails, the timeout (the campaign is cancelled, its emulators stopped), or any exception
on the way, all become a result with status and reason, marked retryable only when another attempt may end
otherwise (:func:`transient`: the same seed and point replay the same failure bit for bit). It writes
the campaign as TOML in a temporary directory and runs it there with ``campaign run``'s own code
(``bench.campaign.runner``: the launcher starts the emulator on a pty in lockstep), without its report, then
reads the run databases back (``bench.report``) and reduces them (:mod:`bench.sweep.reduce`).
"""

from __future__ import annotations

import asyncio
import functools
import hashlib
import importlib.util
import io
import json
import operator
import os
import shutil
import socket
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bench.campaign.errors import CampaignError
from bench.campaign.layout import ResultsDir
from bench.campaign.progress import ConsoleProgress
from bench.errors import EmulatorStartError, LinkError, NoAnswer, UsageError
from bench.experiments.kinds import KINDS
from bench.launcher import use_firmware, use_plant_impl
from bench.report.kinds import ReportContext
from bench.report.runs import RunData, load_runs
from bench.store import RunStore
from bench.sweep import reduce
from bench.sweep.overrides import load_task_campaign
from bench.sweep.rows import STATUS_COMPLETED, STATUS_FAILED, STATUS_TIMEOUT, TRACE_FIELDS
from bench.sweep.spec import Criterion, SweepSpec, run_label
from protocol.constants import FirmwareTarget
from protocol.meta import package_version

TASK_ID_CHARS = 20
"""Hex digits of a task id (80 bits: no two tasks of any sweep meet)."""

CODE_PACKAGES: tuple[str, ...] = ("protocol", "emulator", "bench")
"""The packages whose sources make the code version."""

CODE_SUFFIXES: tuple[str, ...] = (".py", ".toml", ".json")
"""Source and package-data files hashed into the code version."""

TASK_DIR_LABEL = "<task dir>"
"""Stands for the attempt's temporary directory in a reason (so that reasons do not differ by machine)."""

CANCEL_RETRY_S: float = 0.05
"""A timed-out campaign is cancelled again this often until it has stopped (see ``_within``)."""

DEFAULT_BUILDS: tuple[str, str] = ("python", "python")
"""The emulator's builds (firmware, plant implementation) when none are asked for: ``campaign run``'s."""

FIRMWARE_TARGETS: dict[str, FirmwareTarget] = {
    "python": FirmwareTarget.PYTHON,
    "c": FirmwareTarget.C_HOST,
    "avr": FirmwareTarget.AVR,
}
"""What an actuator board running each ``--firmware`` build reports in FIRMWARE_TARGET."""

CAMPAIGN_REFUSED = "campaign refused"
"""How the reason of a task whose campaign the loader refuses begins."""


@dataclass(frozen=True, slots=True)
class TaskSpec:
    """Everything a worker needs to run one task (no reference to the sweep file or the driver)."""

    task_id: str
    index: int
    """The point's number; -1 for the nominal run."""
    seed: int
    params: tuple[tuple[str, Any], ...]
    campaign: Mapping[str, Any]
    """The campaign to run, as parsed TOML (:func:`bench.sweep.overrides.task_campaign`)."""
    labels: tuple[tuple[str, str], ...]
    """Run key -> the run's name in metric names (:func:`bench.sweep.spec.run_label`)."""
    criteria: tuple[Criterion, ...]
    timeout_s: float
    traces: str
    code_version: str
    firmware_version: str
    """What the board must report; "" to take what it reports (the nominal run learns it)."""
    firmware: str = DEFAULT_BUILDS[0]
    """The firmware build every emulator of the task runs (``campaign run --firmware``)."""
    plant_impl: str = DEFAULT_BUILDS[1]
    """What integrates its physical plant (``campaign run --plant-impl``)."""


@dataclass(frozen=True, slots=True)
class TaskResult:
    """One attempt of a task, reduced (what a worker sends back)."""

    task_id: str
    index: int
    attempt: int
    seed: int
    params: tuple[tuple[str, Any], ...]
    status: str
    reason: str
    retryable: bool
    """Another attempt may end otherwise (a timeout, a run or link failure), unlike a refused campaign."""
    metrics: Mapping[str, float] = field(default_factory=dict)
    metric_errors: str = ""
    faults: str = ""
    """Runs whose board latched a fault during the record, and which (``position_step: SOFT_LIMIT``)."""
    passed: bool | None = None
    failed_criteria: tuple[str, ...] = ()
    runs: int = 0
    runs_completed: int = 0
    run_attempts: int = 0
    samples: int = 0
    lost_samples: int = 0
    device_s: float = 0.0
    wall_s: float = 0.0
    started_at: datetime | None = None
    finished_at: datetime | None = None
    worker: str = ""
    code_version: str = ""
    firmware_version: str = ""
    traces: Mapping[str, Mapping[str, Any]] | None = None
    """Run name -> :data:`bench.sweep.rows.TRACE_FIELDS` arrays, when the trace policy keeps this task's
    samples."""


# --- identity ----------------------------------------------------------------------------------------------
def _package_files(name: str) -> list[tuple[str, Path]]:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return []
    root = Path(next(iter(spec.submodule_search_locations)))
    return sorted(
        (f"{name}/{p.relative_to(root).as_posix()}", p)
        for p in root.rglob("*")
        if p.suffix in CODE_SUFFIXES and "__pycache__" not in p.parts and p.is_file()
    )


@functools.cache
def code_version() -> str:
    """``<package version>+<hash>`` of the sources this process imports (computed once per process)."""
    digest = hashlib.sha256()
    for package in CODE_PACKAGES:
        for rel, path in _package_files(package):
            digest.update(rel.encode() + b"\0" + path.read_bytes() + b"\0")
    return f"{package_version()}+{digest.hexdigest()[:12]}"


def task_id(
    campaign: Mapping[str, Any],
    criteria: tuple[Criterion, ...],
    traces: str,
    code: str,
    firmware: str,
    builds: tuple[str, str] = DEFAULT_BUILDS,
) -> str:
    """The hash that identifies a task (see the module docstring); ``builds``: (firmware, plant_impl)."""
    content = {
        "campaign": campaign,
        "criteria": [[c.metric, c.min, c.max] for c in criteria],
        "traces": traces,
        "code_version": code,
        "firmware_version": firmware,
        "builds": list(builds),
    }
    text = json.dumps(content, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:TASK_ID_CHARS]


def _labels(spec: SweepSpec) -> tuple[tuple[str, str], ...]:
    return tuple((r.key, run_label(r)) for r in spec.runs())


def build_tasks(
    spec: SweepSpec, code: str, firmware: str, builds: tuple[str, str] = DEFAULT_BUILDS
) -> tuple[TaskSpec, ...]:
    """Every task of ``spec`` (the points it runs, :attr:`bench.sweep.spec.SweepSpec.indices`), in point
    order, on the emulator ``builds`` (firmware, plant implementation)."""
    labels = _labels(spec)
    out = []
    for i in spec.indices:
        campaign = spec.task_campaign(i)
        params = tuple((p.name, v) for p, v in zip(spec.parameters, spec.design.values[i], strict=True))
        out.append(
            TaskSpec(
                task_id=task_id(campaign, spec.criteria, spec.traces, code, firmware, builds),
                index=i,
                seed=spec.seeds[i],
                params=params,
                campaign=campaign,
                labels=labels,
                criteria=spec.criteria,
                timeout_s=spec.timeout_s,
                traces=spec.traces,
                code_version=code,
                firmware_version=firmware,
                firmware=builds[0],
                plant_impl=builds[1],
            )
        )
    return tuple(out)


def nominal_task(
    spec: SweepSpec,
    code: str,
    timeout_s: float | None = None,
    builds: tuple[str, str] = DEFAULT_BUILDS,
) -> TaskSpec:
    """The base campaign on the sweep's column and experiments, nothing varied: the sweep's reference."""
    campaign = spec.nominal_campaign()
    return TaskSpec(
        task_id=task_id(campaign, spec.criteria, "none", code, "", builds),
        index=-1,
        seed=spec.campaign.seed,
        params=tuple((p.name, p.nominal) for p in spec.parameters),
        campaign=campaign,
        labels=_labels(spec),
        criteria=spec.criteria,
        timeout_s=spec.timeout_s if timeout_s is None else timeout_s,
        traces="none",
        code_version=code,
        firmware_version="",
        firmware=builds[0],
        plant_impl=builds[1],
    )


# --- the worker ---------------------------------------------------------------------------------------------
def transient(exc: BaseException) -> bool:
    """Whether another attempt of the task may end otherwise than with ``exc``.

    Only the machine and the link can make it: a link that gives no answer in time, an OS error, the
    emulator failing to start, a timeout (a loaded machine). Everything else a task meets is decided by its
    seed and point, since the emulator runs in lockstep and replays a run bit for bit: a board's refusal or
    latched fault, a calibration that measures nothing usable, a campaign the loader refuses, a bug. Such a
    failure would come again, so it is not retried."""

    return isinstance(exc, LinkError | NoAnswer | EmulatorStartError | OSError | TimeoutError)


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def run_task(task: TaskSpec, attempt: int = 1) -> TaskResult:
    """Run one attempt of ``task`` in this process and reduce it (see the module docstring)."""
    started = datetime.now(UTC)
    t0 = time.perf_counter()
    base: dict[str, Any] = {
        "task_id": task.task_id,
        "index": task.index,
        "attempt": attempt,
        "seed": task.seed,
        "params": task.params,
        "started_at": started,
        "worker": worker_name(),
        "code_version": code_version(),
    }
    if code_version() != task.code_version:
        reason = (
            f"this worker runs code {code_version()}, the sweep {task.code_version}: install the same "
            "checkout on every worker"
        )
        return _finish(base, t0, status=STATUS_FAILED, reason=reason, retryable=False)
    tmp = tempfile.mkdtemp(prefix=f"sweep-{task.task_id[:8]}-")
    try:
        return _attempt(task, Path(tmp), base, t0)
    except Exception as exc:  # the task's failure, whatever it is, is the row's reason: the sweep goes on
        reason = f"{type(exc).__name__}: {exc}".replace(tmp, TASK_DIR_LABEL)
        return _finish(base, t0, status=STATUS_FAILED, reason=reason, retryable=transient(exc))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _finish(base: Mapping[str, Any], t0: float, **fields: Any) -> TaskResult:
    return TaskResult(**base, **fields, wall_s=time.perf_counter() - t0, finished_at=datetime.now(UTC))


async def _within(coro: Any, timeout_s: float) -> Any:
    """``await coro``, or TimeoutError once ``timeout_s`` has passed, the coroutine then stopped.

    Not ``asyncio.wait_for``: code that awaits a cancelled child task inside ``suppress(CancelledError)``
    swallows its own cancellation too (the bench's client and executor do, in their clean-ups), and
    ``wait_for`` then returns whatever the task went on to return, after the deadline. Here the task is
    cancelled again every CANCEL_RETRY_S until it ends, and a task that outlives its deadline has timed out,
    whatever it returns."""
    task = asyncio.ensure_future(coro)
    await asyncio.wait({task}, timeout=timeout_s)
    if task.done():
        return task.result()
    while not task.done():
        task.cancel()
        await asyncio.wait({task}, timeout=CANCEL_RETRY_S)
    if not task.cancelled():
        task.exception()  # retrieved, so that asyncio does not log it as never retrieved
    raise TimeoutError(f"not finished within {timeout_s:g} s")


def _attempt(task: TaskSpec, tmp: Path, base: dict[str, Any], t0: float) -> TaskResult:
    from bench.campaign.runner import run_campaign

    # this worker's emulators run the sweep's builds (built here when missing; a worker without the
    # compiler fails the task with the reason)
    use_firmware(task.firmware)
    use_plant_impl(task.plant_impl)

    try:
        spec = load_task_campaign(task.campaign, tmp / "campaign.toml")
    except CampaignError as exc:  # e.g. a gain design the designer refuses: a finding, the same every time
        where = f"{exc.key}: " if exc.key else ""
        reason = f"{CAMPAIGN_REFUSED}: {where}{exc.reason}"
        return _finish(base, t0, status=STATUS_FAILED, reason=reason, retryable=False)
    results = ResultsDir.create(tmp / "results", spec, None, None, task.firmware, task.plant_impl)
    quiet = ConsoleProgress(len(spec.runs()), spec.device_s(), stream=io.StringIO())
    status, reason, retryable = STATUS_COMPLETED, "", False
    try:
        outcome = asyncio.run(
            _within(run_campaign(spec, results, progress=quiet, report=False), task.timeout_s)
        )
    except TimeoutError:
        status, retryable = STATUS_TIMEOUT, True
        reason = f"the campaign did not finish within timeout_s = {task.timeout_s:g} s (cancelled)"
    except UsageError as exc:
        status, reason, retryable = STATUS_FAILED, f"{type(exc).__name__}: {exc}", False
    except Exception as exc:  # e.g. a calibration that latched a fault: its records are read below
        status, reason, retryable = STATUS_FAILED, f"{type(exc).__name__}: {exc}", transient(exc)
    else:
        if outcome.failures:
            status, retryable = STATUS_FAILED, bool(outcome.link_failures)
            reason = "; ".join(f"{key}: {error}" for key, error in outcome.failures)
    reason = reason.replace(str(tmp), TASK_DIR_LABEL)
    if status == STATUS_COMPLETED:
        return _collect(task, spec, results, base, t0, status, reason, retryable)
    try:  # what an attempt that failed or timed out left is read for its trace; its status stands
        return _collect(task, spec, results, base, t0, status, reason, retryable)
    except Exception as exc:
        unread = f"{reason} (its records could not be read: {type(exc).__name__}: {exc})"
        return _finish(
            base, t0, status=status, reason=unread.replace(str(tmp), TASK_DIR_LABEL), retryable=retryable
        )


def _firmware_and_faults(runs: list[Any], labels: dict[str, str]) -> tuple[str, dict[str, int]]:
    """The firmware the boards reported (the first run's) and, per run label, every fault bit any of its
    samples showed."""

    firmware = ""
    faults: dict[str, int] = {}
    for run in runs:
        with RunStore.open(run.db_path) as store:
            info = store.runs()[-1]
            if not firmware:
                boards = info.metadata.get("boards", {})
                firmware = str(next(iter(boards.values()), {}).get("identity", {}).get("firmware", ""))
            faults[labels.get(run.key, run.key)] = functools.reduce(
                operator.or_, (s.faults or 0 for s in store.iter_samples(info.run_id)), 0
            )
    return firmware, faults


def _wrong_build(task: TaskSpec, runs: list[RunData]) -> str:
    """Why a run's board was not the firmware build the task asked for ("" when every board was): its
    FIRMWARE_TARGET, recorded with the run's registers."""
    wanted = FIRMWARE_TARGETS.get(task.firmware)
    for run in runs:
        target = run.registers.get("FIRMWARE_TARGET")
        if wanted is not None and target is not None and int(target) != wanted:
            names = {int(t): t.name for t in FirmwareTarget}
            got = names.get(int(target), str(int(target)))
            return (
                f"{run.key}: the board reports FIRMWARE_TARGET {got}, the sweep asked for the "
                f"{task.firmware} build"
            )
    return ""


def _metrics(
    completed: list[Any], labels: dict[str, str], spec: Any, faults: dict[str, int]
) -> tuple[dict[str, float], list[str]]:
    """The task's metrics from its completed runs (the report's run summaries), and the runs they could not
    be measured on."""
    from bench.report.analysis import run_summary

    metrics: dict[str, float] = {}
    errors: list[str] = []
    context = ReportContext(deflection_delays_s=spec.report.deflection_delays_s, kinds=KINDS)
    for run in completed:
        label = labels.get(run.key, run.key)
        summary = run_summary(run, context)
        if "error" in summary:
            errors.append(f"{label}: {summary['error']}")
        metrics.update(reduce.run_metrics(label, summary, run.time_s, run.pwm, faults[label]))
    return metrics, errors


def _collect(
    task: TaskSpec,
    spec: Any,
    results: Any,
    base: dict[str, Any],
    t0: float,
    status: str,
    reason: str,
    retryable: bool,
) -> TaskResult:
    """Read the run databases back; the metrics, the verdict and the trace of the task."""

    labels = dict(task.labels)
    run_specs = spec.runs()
    paths = [results.db_path(r) for r in run_specs if results.db_path(r).exists()]
    runs: list[RunData] = load_runs(paths)
    run_attempts = (
        sum(1 for _ in (results.root / "runs").rglob("*.db")) if (results.root / "runs").exists() else 0
    )
    firmware, faults = _firmware_and_faults(runs, labels)
    completed = [r for r in runs if r.completed]
    if status == STATUS_COMPLETED and len(completed) < len(run_specs):
        missing = [labels.get(r.key, r.key) for r in run_specs if r.key not in {c.key for c in completed}]
        # a run that ended without an error of the link or the board (e.g. aborted on a latched fault):
        # the emulator would replay it
        status, retryable, reason = STATUS_FAILED, False, f"runs not completed: {', '.join(missing)}"
    if status == STATUS_COMPLETED and task.firmware_version and firmware != task.firmware_version:
        status, retryable = STATUS_FAILED, False
        reason = f"the board reports firmware {firmware!r}, the sweep expects {task.firmware_version!r}"
    wrong_build = _wrong_build(task, completed)
    if status == STATUS_COMPLETED and wrong_build:
        status, retryable, reason = STATUS_FAILED, False, wrong_build
    metrics, errors = _metrics(completed, labels, spec, faults)
    passed: bool | None = None
    failed_criteria: tuple[str, ...] = ()
    if status == STATUS_COMPLETED:
        ran = {labels.get(r.key, r.key) for r in completed}
        passed, failed_criteria = reduce.evaluate(
            task.criteria, metrics, {k: v for k, v in faults.items() if k in ran}
        )
    keep = (
        task.traces == "all"
        or (task.traces in ("failed", "not_passed") and status != STATUS_COMPLETED)
        or (task.traces == "not_passed" and passed is False)
    )
    traces = None
    if keep and runs:  # a task that never recorded has no trace to keep
        traces = {labels.get(r.key, r.key): {f.name: r.column_of(f.name) for f in TRACE_FIELDS} for r in runs}
    device_s = sum(r.plan().device_s for r in run_specs if r.key in {c.key for c in completed})
    return _finish(
        base,
        t0,
        status=status,
        reason=reason,
        retryable=retryable and status != STATUS_COMPLETED,
        metrics=metrics,
        metric_errors="; ".join(errors),
        faults="; ".join(f"{k}: {reduce.fault_names(v)}" for k, v in faults.items() if v),
        passed=passed,
        failed_criteria=failed_criteria,
        runs=len(run_specs),
        runs_completed=len(completed),
        run_attempts=run_attempts,
        samples=int(sum(r.time_s.size for r in runs)),
        lost_samples=int(sum(r.lost_samples for r in runs)),
        device_s=device_s,
        firmware_version=firmware,
        traces=traces,
    )
