"""The device clock: runs the bridge's ticks in its time mode (real time, accelerated, lockstep).

The mode and speed are the bridge's (TIME_MODE, SPEED_X100 registers; the command line sets their
initial values), read before every tick, so the host can switch at any time:

- real time / accelerated: tick k starts at the drift-free deadline t0 + k Ts / X (schedule.py), reached
  with the hybrid wait of waiting.py; the lateness of every tick is recorded (lateness.py);
- lockstep: a tick runs only while the host has granted credit (CREDIT_TICKS); otherwise the clock waits
  for the next bytes from the host (:meth:`DeviceClock.wake`), as fast as the host grants. Between ticks
  the clock yields to the event loop at most every LOCKSTEP_YIELD_S (a loop iteration costs more than a
  tick's I/O); the links' input is polled before every tick regardless.

Before every tick the clock calls ``before_tick`` (the app reads the links there, so frames that arrived
are processed before the tick: a setpoint written before a credit lands at exactly the intended tick).
``deliver`` (the app sends what the ticks produced) follows every tick in real time and accelerated mode;
in lockstep it runs at the same yield points, at most every LOCKSTEP_YIELD_S, and whenever the credit is
used up: a write to a pty costs ~0.2 ms under load, more than a tick, so lockstep batches them. Nothing here
touches the firmware's state.
With ``realtime_priority`` the clock's thread runs SCHED_FIFO while the mode is real time (priority.py).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from typing import Protocol

from emulator.devicetime.lateness import LatenessRecorder
from emulator.devicetime.priority import ThreadPriority
from emulator.devicetime.schedule import TickSchedule
from emulator.devicetime.waiting import wait_until
from protocol.constants import TICK_PERIOD_S, TimeMode

MAX_CATCHUP_TICKS: int = 100
"""A real-time or accelerated schedule that has fallen more than this many ticks behind (the process was
stopped, the machine stalled) is re-anchored at the present instead of replaying the backlog at full
speed; the skipped deadlines are counted as missed ticks."""

LOCKSTEP_YIELD_S: float = 0.005
"""In lockstep the clock runs granted ticks back to back for up to this long, then sends what they produced
in one write and yields to the event loop. Every pty write wakes the reader, and on a loaded 2-core machine
a wake-up costs the writer ~1 ms: 1 ms batches gave ~45x real time end to end, 5 ms batches ~53x."""


class Tickable(Protocol):
    """What the clock drives (the bus's Bridge)."""

    @property
    def time_mode(self) -> int: ...
    @property
    def speed_factor(self) -> float: ...
    @property
    def tick_count(self) -> int: ...
    def take_credit(self) -> bool: ...
    def tick(self) -> None: ...


Hook = Callable[[], None]
LatenessHook = Callable[[float, float], None]
"""Receives (lateness of the tick about to run, largest lateness so far), seconds."""
Waiter = Callable[[float], Awaitable[bool]]
"""Waits until a monotonic deadline; returns True if the event loop ran meanwhile (see waiting.py)."""


def _no_hook() -> None:
    return None


def _no_lateness_hook(last_s: float, max_s: float) -> None:
    return None


class DeviceClock:
    """Runs ``target.tick()`` according to the target's time mode until cancelled."""

    def __init__(
        self,
        target: Tickable,
        *,
        before_tick: Hook = _no_hook,
        deliver: Hook = _no_hook,
        report_lateness: LatenessHook = _no_lateness_hook,
        ts_s: float = TICK_PERIOD_S,
        waiter: Waiter = wait_until,
        realtime_priority: bool = False,
    ) -> None:
        self._target = target
        self._waiter = waiter
        self._use_realtime_priority = realtime_priority
        self.priority = ThreadPriority()
        self._before_tick = before_tick
        self._deliver = deliver
        self._report_lateness = report_lateness
        self._schedule = TickSchedule(ts_s)
        self._anchored_for: tuple[int, float] | None = None
        self._wake = asyncio.Event()
        self.lateness = LatenessRecorder()
        self.delivery_lateness = LatenessRecorder()
        """Real time: how long after its deadline each tick's output (its telemetry) was handed to the
        links; what a host sees, where :attr:`lateness` is when the tick started."""
        self.ticks_run = 0

    def wake(self) -> None:
        """Bytes arrived from the host: a waiting lockstep clock re-checks its credit."""
        self._wake.set()

    async def run(self) -> None:
        """Tick forever (cancel the task to stop)."""
        try:
            await self._run()
        finally:
            self.priority.set_realtime(False)

    async def _run(self) -> None:
        target = self._target
        use_priority = self._use_realtime_priority
        priority = self.priority
        while True:
            mode = target.time_mode
            if use_priority:
                priority.set_realtime(mode == TimeMode.REALTIME)
            if mode == TimeMode.LOCKSTEP:
                self._anchored_for = None
                await self._lockstep_step()
            else:
                await self._scheduled_step()

    async def _lockstep_step(self) -> None:
        """Run granted ticks back to back for up to LOCKSTEP_YIELD_S, then deliver and yield; with no
        credit left, deliver and wait for the host's next bytes."""
        target = self._target
        before_tick = self._before_tick
        self._wake.clear()
        end = time.monotonic() + LOCKSTEP_YIELD_S
        while True:
            before_tick()
            if target.time_mode != TimeMode.LOCKSTEP:
                break  # a frame just served switched the time mode
            if not target.take_credit():
                self._deliver()
                await self._wake.wait()
                return
            target.tick()
            self.ticks_run += 1
            if time.monotonic() >= end:
                break
        self._deliver()
        await asyncio.sleep(0)  # let the loop run timers, writers and readers

    async def _scheduled_step(self) -> None:
        target = self._target
        mode = target.time_mode
        speed = target.speed_factor if mode == TimeMode.ACCELERATED else 1.0
        schedule = self._schedule
        tick = target.tick_count
        if self._anchored_for != (mode, speed):
            schedule.anchor(time.monotonic(), tick, speed)
            self._anchored_for = (mode, speed)
        self.lateness.add_missed(schedule.catch_up(time.monotonic(), tick, MAX_CATCHUP_TICKS))
        deadline = schedule.deadline(tick)
        yielded = await self._waiter(deadline)
        lateness_s = time.monotonic() - deadline
        if target.time_mode != mode or (mode == TimeMode.ACCELERATED and target.speed_factor != speed):
            return  # the host changed the time mode or speed while we waited: start over
        lateness = self.lateness
        lateness.record(lateness_s, schedule.period_s)
        self._report_lateness(lateness.last_s, lateness.max_s)
        self._before_tick()
        target.tick()
        self.ticks_run += 1
        self._deliver()
        self.delivery_lateness.record(time.monotonic() - deadline, schedule.period_s)
        if not yielded:
            await asyncio.sleep(0)
