"""Waking up on time for a tick deadline without a real-time OS.

asyncio cannot wake precisely: epoll_wait takes whole milliseconds, and the timeout is rounded up to them
TWICE - by ``selectors.EpollSelector.select`` (``math.ceil(t * 1e3) * 1e-3``) and again by
``select.epoll.poll``, where the float product is often just above the integer (8.5 ms -> 0.009000000000000001
s -> 10 ms). Measured on this machine: ``asyncio.sleep(0.0085)`` returns 1.7 ms late at the median, 2.2 ms at
p99. ``time.sleep`` is precise to about 0.1 ms (Python 3.11 uses ``clock_nanosleep``) but blocks the event
loop. So the wait is hybrid:

1. ``await asyncio.sleep(remaining - guard)`` with guard = 2.5 ms (TICK_SLEEP_GUARD_S; the 1.5 ms one might
   expect from a 1 ms granularity is not enough, see above): the loop keeps serving the links for all but
   the last 2.5 ms of the period;
2. ``time.sleep`` until spin = 0.2 ms (TICK_SPIN_S) before the deadline: blocks the loop for at most
   ~2.3 ms per tick, which the kernel's pty/socket buffers absorb;
3. a busy-wait on ``time.monotonic()`` for the last 0.2 ms, which absorbs the kernel's timer slack
   (50 us by default) and wake-up latency. It costs at most 2 % of one core at 100 Hz.

The bench (benchmarks/bench_emulator.py) measures this against plain ``asyncio.sleep`` in the same run.
"""

from __future__ import annotations

import asyncio
import time

TICK_SLEEP_GUARD_S: float = 0.0025
"""The tick loop sleeps in asyncio only until this long before a deadline, then finishes with a precise
wait. Measured here: asyncio oversleeps by up to 2 ms (+ wake-up latency), not 1 ms, because the timeout is
rounded up to whole milliseconds twice, by selectors and by select.epoll (see devicetime/waiting.py)."""

TICK_SPIN_S: float = 0.0002
"""The last part of the precise wait is a busy-wait on the monotonic clock (absorbs the kernel's timer
slack and wake-up latency of time.sleep)."""


def precise_wait(deadline_s: float) -> None:
    """Block until ``time.monotonic() >= deadline_s``: time.sleep, then spin the last TICK_SPIN_S."""
    remaining = deadline_s - time.monotonic()
    if remaining > TICK_SPIN_S:
        time.sleep(remaining - TICK_SPIN_S)
    while time.monotonic() < deadline_s:
        pass


async def wait_until(deadline_s: float) -> bool:
    """Return at or just after the monotonic instant ``deadline_s``; True if the event loop ran meanwhile.

    A deadline already past returns at once (False): the caller should then yield to the loop itself.
    """
    remaining = deadline_s - time.monotonic()
    if remaining <= 0.0:
        return False
    yielded = False
    if remaining > TICK_SLEEP_GUARD_S:
        await asyncio.sleep(remaining - TICK_SLEEP_GUARD_S)
        yielded = True
    precise_wait(deadline_s)
    return yielded


async def asyncio_sleep_until(deadline_s: float) -> bool:
    """The naive wait, for comparison only: ``asyncio.sleep`` for the whole remaining time (late by up to
    ~2 ms, see above). The benchmark measures it as the baseline of :func:`wait_until`."""
    remaining = deadline_s - time.monotonic()
    if remaining <= 0.0:
        return False
    await asyncio.sleep(remaining)
    return True
