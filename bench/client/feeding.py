"""Keeping the watchdogs of the boards this host holds fed, in every time mode.

A board's watchdog counts device ticks since the last frame for it and trips after
``ceil(WATCHDOG_MS / 10)`` of them. The feeder sends a KeepAlive listing every held board:

- in real time (or accelerated device time) from a background task, a few times per watchdog period of
  wall time (the device's ticks pass on their own);
- in lockstep from :meth:`WatchdogFeeder.grants`: the device runs only the ticks the host grants, so credit
  is handed out in pieces, each grant allowed only while the ticks granted stay within a watchdog period
  of the device tick known when the last KeepAlive was sent (a KeepAlive is sent first when they would
  not). However late the device processes that KeepAlive, it is never more than one watchdog period of
  device time from the next.

Leases (:mod:`bench.client.ownership`) lapse in host time; a lapsed claim's ``on_lapse`` callback runs and
its board is no longer fed.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable, Sequence

from bench.client.ownership import Claim, Ownership
from protocol.constants import TICK_PERIOD_S

log = logging.getLogger(__name__)

KEEPALIVE_FRACTION: float = 0.25
"""Real time: the feeder sends a KeepAlive this often, as a fraction of the shortest held watchdog."""

MIN_KEEPALIVE_PERIOD_S: float = 0.005
"""Shortest wall time between two KeepAlives (a very short watchdog at a high speed factor)."""

WATCHDOG_MARGIN_TICKS: int = 2
"""Lockstep: the credit granted past the last KeepAlive stays this many ticks inside the watchdog."""

SendKeepAlive = Callable[[Sequence[int]], Awaitable[int]]
"""Send one KeepAlive for these boards; returns the device tick."""
Lapsed = Callable[[Claim], Awaitable[None] | None]


def watchdog_budget_ticks(watchdog_ms: float) -> float:
    """Device ticks that may pass between two frames for a board without tripping it (inf: no watchdog)."""
    if watchdog_ms <= 0:
        return math.inf
    return max(1, math.ceil(watchdog_ms / 1000.0 / TICK_PERIOD_S) - WATCHDOG_MARGIN_TICKS)


class WatchdogFeeder:
    """The held boards of one client and what keeps them fed (see the module doc)."""

    def __init__(self, send: SendKeepAlive) -> None:
        self.ownership = Ownership()
        self._send = send
        self._budgets: dict[int, float] = {}
        self._on_lapse: dict[int, Lapsed] = {}
        self._task: asyncio.Task[None] | None = None
        self._wake = asyncio.Event()
        self.fed_tick: int = 0
        """Lockstep: the device tick known when the last KeepAlive was sent."""
        self.sent = 0
        self.failures = 0

    # --- claims -----------------------------------------------------------------------------------------
    def claim(
        self,
        boards: Iterable[int],
        owner: str,
        watchdog_ms: dict[int, float],
        *,
        lease_s: float | None = None,
        on_lapse: Lapsed | None = None,
    ) -> None:
        """Take (or renew) the boards for ``owner`` (raises :class:`bench.client.ownership.BoardHeld`)."""
        wanted = list(boards)
        self.ownership.claim(wanted, owner, time.monotonic(), lease_s)
        for board in wanted:
            self._budgets[board] = watchdog_budget_ticks(watchdog_ms.get(board, 0.0))
            if on_lapse is not None:
                self._on_lapse[board] = on_lapse
        self._wake.set()

    def release(self, boards: Iterable[int] | None, owner: str) -> list[int]:
        released = self.ownership.release(boards, owner)
        for board in released:
            self._budgets.pop(board, None)
            self._on_lapse.pop(board, None)
        return released

    def held(self) -> tuple[int, ...]:
        return self.ownership.held()

    @property
    def budget_ticks(self) -> float:
        """The shortest watchdog of the held boards, in ticks (inf when none has one)."""
        held = self.ownership.held()
        return min((self._budgets.get(b, math.inf) for b in held), default=math.inf)

    async def _lapse(self) -> None:
        for claim in self.ownership.lapse(time.monotonic()):
            self._budgets.pop(claim.board, None)
            callback = self._on_lapse.pop(claim.board, None)
            log.info("board 0x%02X: the lease of %s lapsed; no longer fed", claim.board, claim.owner)
            if callback is not None:
                result = callback(claim)
                if result is not None:
                    await result

    async def feed(self, known_tick: int | None) -> None:
        """Send one KeepAlive for every held board now (nothing when none is held)."""
        await self._lapse()
        held = self.ownership.held()
        if not held:
            return
        tick = await self._send(held)
        self.sent += 1
        self.fed_tick = max(known_tick or 0, tick)

    # --- real time ---------------------------------------------------------------------------------------
    def start(self, speed_factor: float) -> None:
        """Feed from a background task (real time or accelerated device time at ``speed_factor``)."""
        if self._task is None:
            self._speed = max(speed_factor, 1e-6)
            self._task = asyncio.get_running_loop().create_task(self._run(), name="watchdog feeder")

    def _period(self) -> float:
        budget = self.budget_ticks
        if math.isinf(budget):
            return math.inf
        return max(MIN_KEEPALIVE_PERIOD_S, budget * TICK_PERIOD_S * KEEPALIVE_FRACTION / self._speed)

    async def _run(self) -> None:
        while True:
            period = self._period()
            expiry = self.ownership.next_expiry_s() - time.monotonic()
            wait = min(period, max(expiry, 0.0))
            self._wake.clear()
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._wake.wait(), None if math.isinf(wait) else wait)
            try:
                await self.feed(None)
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # a lost KeepAlive is retried at the next period; the board may trip
                self.failures += 1
                log.warning("keep-alive failed: %s", exc)

    async def stop(self) -> None:
        task, self._task = self._task, None
        if task is not None:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await task

    # --- lockstep ----------------------------------------------------------------------------------------
    async def grants(
        self,
        granted: int,
        n: int,
        known_tick: Callable[[], int],
        wait_for_tick: Callable[[int], Awaitable[None]],
    ) -> AsyncIterator[int]:
        """Lockstep: yield the pieces in which to grant ``n`` ticks beyond ``granted`` (the device's TICK plus
        its remaining credit), feeding the held boards between pieces as the module doc says."""
        while n > 0:
            budget = self.budget_ticks
            if math.isinf(budget):
                yield n
                return
            room = self.fed_tick + int(budget) - granted
            if room <= 0:
                await self.feed(known_tick())
                room = self.fed_tick + int(budget) - granted
                if room <= 0:  # the device has not run the credit it has: let it catch up first
                    await wait_for_tick(granted - int(budget) + 1)
                    continue
            piece = min(n, room)
            yield piece
            granted += piece
            n -= piece
