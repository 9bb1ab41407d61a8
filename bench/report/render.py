"""Draw the report's figures on every core: one kind's figures per task, in forked worker processes.

The figures are most of a report's time (about half of it matplotlib drawing and PNG encoding), and each
kind's figures depend only on the runs already read, so they are drawn side by side. Workers are forked
(where the platform can): they inherit the runs read by the parent instead of receiving a pickled copy,
and matplotlib is already imported. Each task returns the paths and captions it wrote; an error in a
worker is raised in the parent, as a serial report would raise it. Where fork is unavailable, or only one
core or one task is there, the figures are drawn in this process, in the same order. A worker ends when
its parent does, even by SIGKILL (a campaign killed while it builds its report leaves no process behind:
idle pool workers would otherwise wait on their task pipe for ever).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from bench.report.kinds import Figure

FigureTask = Callable[[], list[Figure]]
"""One kind's figures (drawn and written when called)."""

_TASKS: Sequence[FigureTask] = ()
"""The tasks of the pool being run: set before the workers fork, so they inherit them."""


PARENT_POLL_S: float = 0.5
"""Where the kernel cannot signal a worker at its parent's death, how often the worker looks."""

_PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal a process receives when its parent dies (Linux)."""


def _die_with(parent: int) -> None:
    """Worker initializer: end this worker when ``parent`` ends."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        armed = libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):  # not Linux
        armed = False
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)
    if not armed:

        def watch() -> None:
            while os.getppid() == parent:
                time.sleep(PARENT_POLL_S)
            os._exit(1)

        threading.Thread(target=watch, name="parent watch", daemon=True).start()


def _run_task(index: int) -> list[Figure]:
    return _TASKS[index]()


def workers_for(tasks: int) -> int:
    """Worker processes for ``tasks`` figure tasks: one per core this process may use, at most one a task."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cores = os.cpu_count() or 1
    return max(1, min(cores, tasks))


def draw_all(tasks: Sequence[FigureTask]) -> list[list[Figure]]:
    """Run every task (in parallel where there are cores and fork); their results in the tasks' order."""
    global _TASKS
    workers = workers_for(len(tasks))
    if workers < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [task() for task in tasks]
    _TASKS = tasks
    try:
        context = multiprocessing.get_context("fork")
        pool = ProcessPoolExecutor(
            max_workers=workers, mp_context=context, initializer=_die_with, initargs=(os.getpid(),)
        )
        with pool:
            return list(pool.map(_run_task, range(len(tasks))))
    finally:
        _TASKS = ()


def written(figures: Sequence[list[Figure]]) -> list[Path]:
    """Every path the tasks wrote."""
    return [path for made in figures for path, _ in made]
