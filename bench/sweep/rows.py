"""What one row of a sweep holds: the fields every task's row has, then its parameters and its metrics.

The Parquet schema (:mod:`bench.sweep.store`) and docs/sweeps.md follow :data:`FIELDS`. Parameters are
columns ``param.<name>`` (typed as their distribution: float, int, string or bool), metrics
``metric.<run>.<metric>`` (float, NaN or null where a task has none). Fields marked ``wall`` depend on the
machine and the moment rather than on the task; two runs of the same sweep agree on every other field.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from bench.records import STORED_SAMPLE_FIELDS

if TYPE_CHECKING:
    from bench.sweep.tasks import TaskResult

TRACE_FIELDS = tuple(f for f in STORED_SAMPLE_FIELDS if f.name != "board")
"""The columns of a kept trace, per run: every field of a stored sample (the record specification,
bench/records.py) but the board, which a run's trace has one of."""

PARAM_PREFIX = "param."
METRIC_PREFIX = "metric."

STATUS_COMPLETED = "completed"
STATUS_FAILED = "failed"
STATUS_TIMEOUT = "timeout"
STATUSES: tuple[str, ...] = (STATUS_COMPLETED, STATUS_FAILED, STATUS_TIMEOUT)


@dataclass(frozen=True, slots=True)
class Field:
    """One column every row has."""

    name: str
    type: str
    """``string``, ``int64``, ``float64``, ``bool``, ``timestamp`` (UTC, microseconds) or ``list<string>``."""
    doc: str
    wall: bool = False
    """Depends on where and when the task ran (not compared between two runs of a sweep)."""


FIELDS: tuple[Field, ...] = (
    Field(
        "task_id", "string", "hash of the task's campaign, criteria, trace policy, code and firmware versions"
    ),
    Field("index", "int64", "the point's number in the sweep, from 0"),
    Field("seed", "int64", "the campaign's seed (the emulator's), from numpy.random.SeedSequence.spawn"),
    Field("status", "string", "completed: every run completed; failed; timeout (the last attempt's)"),
    Field("reason", "string", "why the task failed or timed out ('' when completed)"),
    Field("passed", "bool", "every criterion holds (null unless completed)"),
    Field("failed_criteria", "list<string>", "the criteria that do not hold, and the runs that faulted"),
    Field("attempts", "int64", "attempts of the task (a failed or timed-out attempt is retried)"),
    Field("retry_reason", "string", "why the first attempt failed, when the task was retried"),
    Field("runs", "int64", "runs of the task's campaign"),
    Field("runs_completed", "int64", "of them, completed"),
    Field("run_attempts", "int64", "run databases the campaign wrote, earlier attempts set aside included"),
    Field("samples", "int64", "telemetry samples recorded"),
    Field("lost_samples", "int64", "samples lost on the link (gaps)"),
    Field("device_s", "float64", "device time of the completed runs' plans, s"),
    Field("metric_errors", "string", "runs whose metrics could not be computed, and why"),
    Field("faults", "string", "runs whose board latched a fault (FAULTS bits) during the record"),
    Field("traces", "bool", "the task's samples are kept in traces/"),
    Field("code_version", "string", "package version and hash of the bench, protocol and emulator sources"),
    Field("firmware_version", "string", "the firmware version the emulated board reports"),
    Field("wall_s", "float64", "wall time of the last attempt, s", wall=True),
    Field("total_wall_s", "float64", "wall time of all attempts, s", wall=True),
    Field("started_at", "timestamp", "when the last attempt started (UTC)", wall=True),
    Field("finished_at", "timestamp", "when it finished (UTC)", wall=True),
    Field("worker", "string", "host:pid of the process that ran the last attempt", wall=True),
)

WALL_FIELDS: frozenset[str] = frozenset(f.name for f in FIELDS if f.wall)


def param_column(name: str) -> str:
    return PARAM_PREFIX + name


def metric_column(name: str) -> str:
    return METRIC_PREFIX + name


def make_row(attempts: Sequence[TaskResult]) -> dict[str, Any]:
    """The row of a task from its attempts, in order (the last one decides the status)."""
    last = attempts[-1]
    row: dict[str, Any] = {
        "task_id": last.task_id,
        "index": last.index,
        "seed": last.seed,
        "status": last.status,
        "reason": last.reason,
        "passed": last.passed,
        "failed_criteria": list(last.failed_criteria),
        "attempts": len(attempts),
        "retry_reason": attempts[0].reason if len(attempts) > 1 else "",
        "runs": last.runs,
        "runs_completed": last.runs_completed,
        "run_attempts": last.run_attempts,
        "samples": last.samples,
        "lost_samples": last.lost_samples,
        "device_s": last.device_s,
        "metric_errors": last.metric_errors,
        "faults": last.faults,
        "traces": last.traces is not None,
        "code_version": last.code_version,
        "firmware_version": last.firmware_version,
        "wall_s": last.wall_s,
        "total_wall_s": sum(a.wall_s for a in attempts),
        "started_at": last.started_at,
        "finished_at": last.finished_at,
        "worker": last.worker,
    }
    row.update({param_column(k): v for k, v in last.params})
    row.update({metric_column(k): v for k, v in last.metrics.items()})
    return row


def comparable(row: Mapping[str, Any]) -> dict[str, Any]:
    """``row`` without its wall fields (what two runs of the same task agree on)."""
    return {k: v for k, v in row.items() if k not in WALL_FIELDS}
