"""Where tasks run: a process pool on this machine's cores (the default: nothing to start), or an existing
Dask distributed cluster. Both take the same tasks and hand back the same results, one at a time as they
finish.

The tasks are pure Python (the bench process and its emulator subprocess), so parallelism is processes: the
pool has one process per worker, and a Dask worker should run one thread per process (``dask worker ADDRESS
--nthreads 1 --nworkers N``); a worker with more threads is reported (its tasks would share one GIL).

An exception escaping the task function (it returns the task's own failures as results) is the executor's
to retry: Dask's ``retries``, or, for a pool whose process died, one resubmission to a new pool. Then it is
the task's result, with status ``failed`` and the exception as its reason.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import UTC, datetime
from typing import Any

from bench.errors import LinkError
from bench.sweep import pool_process
from bench.sweep.rows import STATUS_FAILED
from bench.sweep.tasks import TaskResult, TaskSpec, run_task

POOL_RESUBMITS: int = 1
"""A task whose pool process died is resubmitted this many times to a new pool."""

DASK_RETRIES: int = 1
"""Dask's own retries of a task whose function raised (``Client.submit(retries=...)``)."""

DASK_CONNECT_TIMEOUT_S: float = 10.0

TaskFunction = Callable[[TaskSpec, int], TaskResult]


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def executor_failure(task: TaskSpec, attempt: int, exc: BaseException) -> TaskResult:
    """The result of an attempt whose function did not return: the exception is the reason."""
    now = datetime.now(UTC)
    return TaskResult(
        task_id=task.task_id,
        index=task.index,
        attempt=attempt,
        seed=task.seed,
        params=task.params,
        status=STATUS_FAILED,
        reason=f"executor: {type(exc).__name__}: {exc}",
        retryable=False,
        started_at=now,
        finished_at=now,
        code_version=task.code_version,
    )


class Executor(ABC):
    """Runs attempts of tasks; :meth:`next_done` returns them as they finish."""

    workers: int
    """How many attempts run at once."""
    description: str
    warnings: list[str]

    @abstractmethod
    def submit(self, task: TaskSpec, attempt: int) -> None: ...

    @abstractmethod
    def next_done(self) -> tuple[TaskSpec, TaskResult]:
        """Block until an attempt finishes; its task and result (never raises for the task's sake)."""

    @property
    @abstractmethod
    def pending(self) -> int:
        """Attempts submitted and not yet returned by :meth:`next_done`."""

    @abstractmethod
    def close(self) -> None:
        """Stop: attempts not started are dropped, running ones end with their processes."""

    def __enter__(self) -> Executor:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass
class _Submitted:
    task: TaskSpec
    attempt: int
    resubmits: int = 0
    generation: int = 0


class LocalPool(Executor):
    """A pool of ``workers`` processes on this machine, started fresh (``spawn``: a new interpreter, not a
    fork of the driver with its threads)."""

    def __init__(self, workers: int | None = None, function: TaskFunction = run_task) -> None:
        self.workers = workers if workers is not None else default_workers()
        if self.workers < 1:
            raise ValueError(f"a pool needs at least one worker, got {self.workers}")
        self.description = f"process pool, {self.workers} worker{'s' if self.workers != 1 else ''}"
        self.warnings = []
        self._function = function
        self._generation = 0
        self._pool = self._new_pool()
        self._futures: dict[cf.Future[TaskResult], _Submitted] = {}

    def _new_pool(self) -> cf.ProcessPoolExecutor:
        context = multiprocessing.get_context("spawn")
        self._barrier = context.Barrier(self.workers)
        return cf.ProcessPoolExecutor(
            max_workers=self.workers,
            mp_context=context,
            initializer=pool_process.initialize,
            initargs=(self._barrier, os.getpid()),
        )

    def start(self) -> float:
        """Start every worker process and wait until each has imported what a task needs; the seconds it
        took. A sweep need not call it (its first tasks start the processes); a benchmark separates them."""
        t0 = time.perf_counter()
        pids = {f.result() for f in [self._pool.submit(pool_process.ready) for _ in range(self.workers)]}
        if len(pids) != self.workers:
            raise RuntimeError(f"{len(pids)} of {self.workers} pool processes answered")
        return time.perf_counter() - t0

    def _submit(self, entry: _Submitted) -> None:
        if entry.generation < self._generation:
            entry.generation = self._generation
        self._futures[self._pool.submit(self._function, entry.task, entry.attempt)] = entry

    def submit(self, task: TaskSpec, attempt: int) -> None:
        self._submit(_Submitted(task, attempt, generation=self._generation))

    @property
    def pending(self) -> int:
        return len(self._futures)

    def next_done(self) -> tuple[TaskSpec, TaskResult]:
        while True:
            done, _ = cf.wait(self._futures, return_when=cf.FIRST_COMPLETED)
            future = next(iter(done))
            entry = self._futures.pop(future)
            try:
                return entry.task, future.result()
            except cf.process.BrokenProcessPool as exc:
                if entry.resubmits >= POOL_RESUBMITS:
                    return entry.task, executor_failure(entry.task, entry.attempt, exc)
                if entry.generation == self._generation:  # the first of its pool's futures to tell
                    self._pool.shutdown(wait=False, cancel_futures=True)
                    self._generation += 1
                    self._pool = self._new_pool()
                entry.resubmits += 1
                self._submit(entry)
            except Exception as exc:
                return entry.task, executor_failure(entry.task, entry.attempt, exc)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._futures.clear()


@dataclass
class DaskCluster(Executor):
    """The Dask distributed cluster whose scheduler is at ``address`` (``tcp://host:port``)."""

    address: str
    function: TaskFunction = run_task
    warnings: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        from distributed import Client, as_completed

        try:
            self._client = Client(self.address, timeout=DASK_CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError) as exc:
            raise LinkError(f"cannot reach the Dask scheduler at {self.address}: {exc}") from None
        workers = self._client.scheduler_info().get("workers", {})
        if not workers:
            self._client.close()
            raise LinkError(f"the Dask cluster at {self.address} has no workers: start some with dask worker")
        threads = {w.get("name", k): int(w.get("nthreads", 1)) for k, w in workers.items()}
        many = [str(name) for name, n in threads.items() if n > 1]
        if many:
            self.warnings.append(
                f"Dask workers {', '.join(many)} run several threads: the tasks are pure Python and share "
                "one GIL there; start workers with --nthreads 1 --nworkers N"
            )
        self.workers = sum(threads.values())
        self.description = f"Dask cluster {self.address}, {len(threads)} workers, {self.workers} threads"
        # this client's loop: the client is not made the process's default one (a library must not)
        self._as_completed = as_completed(loop=self._client.loop)
        self._submitted: dict[str, tuple[TaskSpec, int]] = {}

    def start(self) -> float:
        """Import what a task needs in every worker now (``Client.run``); the seconds it took."""
        t0 = time.perf_counter()
        self._client.run(pool_process.import_task_modules)
        return time.perf_counter() - t0

    def submit(self, task: TaskSpec, attempt: int) -> None:
        key = f"sweep-task-{task.task_id}-a{attempt}"
        future = self._client.submit(self.function, task, attempt, key=key, pure=False, retries=DASK_RETRIES)
        self._submitted[future.key] = (task, attempt)
        self._as_completed.add(future)

    @property
    def pending(self) -> int:
        return len(self._submitted)

    def next_done(self) -> tuple[TaskSpec, TaskResult]:
        future: Any = next(self._as_completed)
        task, attempt = self._submitted.pop(future.key)
        try:
            return task, future.result()
        except Exception as exc:  # the function raised on every Dask retry, or its worker was lost
            return task, executor_failure(task, attempt, exc)
        finally:
            future.release()

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._client.cancel(list(self._as_completed.futures))
        self._submitted.clear()
        self._client.close()
