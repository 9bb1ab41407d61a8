"""Draw the report's figures on every core: one kind's figures per task, in forked worker processes.

The figures are most of a report's time (about half of it matplotlib drawing and PNG encoding), and each
kind's figures depend only on the runs already read, so they are drawn side by side. Workers are forked
(where the platform can): they inherit the runs read by the parent instead of receiving a pickled copy,
and matplotlib is already imported. Each task returns the paths and captions it wrote; an error in a
worker is raised in the parent, as a serial report would raise it. Where fork is unavailable, or only one
core or one task is there, the figures are drawn in this process, in the same order.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from bench.report.kinds import Figure

FigureTask = Callable[[], list[Figure]]
"""One kind's figures (drawn and written when called)."""

_TASKS: Sequence[FigureTask] = ()
"""The tasks of the pool being run: set before the workers fork, so they inherit them."""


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
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            return list(pool.map(_run_task, range(len(tasks))))
    finally:
        _TASKS = ()


def written(figures: Sequence[list[Figure]]) -> list[Path]:
    """Every path the tasks wrote."""
    return [path for made in figures for path, _ in made]
