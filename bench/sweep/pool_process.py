"""What a local pool process runs before its first task: light on purpose.

A spawned pool process unpickles its initializer before it runs it, importing the initializer's module;
this one imports only the standard library, so the process asks to die with the driver (and leaves if the
driver is already gone) within a fraction of a second of starting, and only then imports what a task needs
(numpy, scipy, python-control among them: seconds on a loaded machine). A driver SIGKILLed at any moment
leaves no pool process behind, nor (once its pool processes are gone) the multiprocessing resource tracker,
which exits when the last process holding its pipe does.
"""

from __future__ import annotations

import contextlib
import ctypes
import importlib
import os
import signal
import sys
from typing import Any

PR_SET_PDEATHSIG: int = 1
"""prctl(2) option (linux/prctl.h): the signal the kernel sends this process when its parent dies."""

TASK_MODULES: tuple[str, ...] = ("bench.campaign.runner", "bench.report.analysis", "bench.sweep.reduce")
"""What a task imports (numpy, scipy, python-control among them): a pool process imports them as it starts."""

POOL_READY_TIMEOUT_S: float = 120.0

_ready_barrier: Any = None


def die_with_parent(parent_pid: int) -> None:
    """Have Linux SIGTERM this process when ``parent_pid`` (its parent) dies, and exit at once when it
    already has (the request covers only a death after it). Elsewhere than on Linux only the check is
    made."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent_pid:  # reparented: the driver died before the request was made
        os._exit(1)


def import_task_modules() -> int:
    """Import :data:`TASK_MODULES` in this process; its pid."""
    for name in TASK_MODULES:
        importlib.import_module(name)
    return os.getpid()


def initialize(barrier: Any, parent_pid: int) -> None:
    """In each pool process: die with the driver, leave Ctrl-C to it (it stops the sweep in order), then
    import what a task needs."""
    global _ready_barrier
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import_task_modules()
    _ready_barrier = barrier


def ready() -> int:
    """Wait until every pool process runs this (so each has started and imported); its pid."""
    _ready_barrier.wait(POOL_READY_TIMEOUT_S)
    return os.getpid()
