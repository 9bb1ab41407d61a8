"""Real-time scheduling for the device clock's thread while device time is real time.

On a loaded machine the scheduler, not the wait method, dominates tick lateness: with the other engineers'
jobs on both cores (load average 2.7) a normal (SCHED_OTHER) process woke its ticks 6.2 ms late at p99;
the same loop under SCHED_FIFO woke 0.012 ms late at p99 (max 0.44 ms). So while TIME_MODE is real time
the clock's thread runs SCHED_FIFO at a low real-time priority (REALTIME_SCHED_PRIORITY), with
SCHED_RESET_ON_FORK so that processes it starts do not inherit it. That costs the machine little: in real
time the thread sleeps except for ~0.1-1 ms of work and <= 0.2 ms of spin per 10 ms tick, and the kernel's
real-time throttling (sched_rt_runtime_us, 95 %) bounds it anyway. In accelerated and lockstep modes, which
may run flat out, the thread goes back to SCHED_OTHER so it never starves the host on the same machine.

Changing the policy needs CAP_SYS_NICE (root); without it the clock stays SCHED_OTHER and logs it once.
On Linux these calls act on the calling thread only (pid 0), so an in-process emulator thread changes
nothing for the rest of its process.
"""

from __future__ import annotations

import logging
import os

REALTIME_SCHED_PRIORITY: int = 10
"""SCHED_FIFO priority of the device-clock thread in real-time mode (1..99; low among real-time tasks,
above every normal one). Measured on the shared 2-core machine at load average 2.7: tick lateness p99
6.2 ms under SCHED_OTHER, 0.012 ms under SCHED_FIFO (see emulator/devicetime/priority.py)."""

log = logging.getLogger(__name__)


class ThreadPriority:
    """Switches the calling thread between SCHED_FIFO and SCHED_OTHER; remembers what it could do."""

    __slots__ = ("_denied", "realtime")

    def __init__(self) -> None:
        self.realtime = False
        self._denied = False

    def set_realtime(self, wanted: bool) -> bool:
        """Make the calling thread real-time (``wanted``) or normal; True if it is real-time afterwards."""
        if wanted == self.realtime or (wanted and self._denied) or not hasattr(os, "sched_setscheduler"):
            return self.realtime
        try:
            if wanted:
                os.sched_setscheduler(
                    0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(REALTIME_SCHED_PRIORITY)
                )
            else:
                os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        except OSError as error:
            if wanted:
                self._denied = True
                log.info("real-time scheduling not available (%s): tick timing may suffer under load", error)
            return self.realtime
        self.realtime = wanted
        log.debug("device clock thread: %s", "SCHED_FIFO" if wanted else "SCHED_OTHER")
        return self.realtime
