"""One consumer's telemetry for one board: a bounded queue read as an async iterator.

The reader task offers samples without ever waiting; when the queue is full the new sample is dropped and
counted, and the next sample delivered carries a :class:`Gap` saying how many were lost on the link and
how many were dropped here. The queue ends with the link: queued samples are still delivered, then the
iterator stops (this program closed the client) or raises the link's error (the device went away).
"""

from __future__ import annotations

import asyncio
import collections
from collections.abc import Callable

from bench.records import Gap, TelemetrySample

TELEMETRY_QUEUE_SAMPLES: int = 4096
"""Capacity of each consumer's telemetry queue; beyond it new samples are dropped and counted."""


class TelemetryStream:
    """Async iterator of one board's :class:`TelemetrySample` s; create with ``BoardClient.telemetry``."""

    def __init__(
        self,
        board: int,
        *,
        capacity: int = TELEMETRY_QUEUE_SAMPLES,
        on_close: Callable[[TelemetryStream], None] | None = None,
    ) -> None:
        if capacity < 1:
            raise ValueError(f"telemetry queue capacity must be >= 1, got {capacity}")
        self.board = board
        self.capacity = capacity
        self._items: collections.deque[TelemetrySample] = collections.deque()
        self._ready = asyncio.Event()
        self._on_close = on_close
        self._ended = False
        self._error: BaseException | None = None
        self._last_tick: int | None = None
        self._pending_link = 0
        self._pending_dropped = 0
        self.received = 0
        self.delivered = 0
        self.dropped = 0
        self.link_lost = 0

    # --- reader side (never blocks) ---------------------------------------------------------------------
    def offer(self, sample: TelemetrySample, link_lost_before: int, period_ticks: int) -> None:
        """Queue a sample, or drop and count it when the queue is full."""
        if self._ended:
            return
        self.received += 1
        if self._last_tick is None:
            link_lost_before = 0  # losses before this consumer subscribed are not its gaps
        self.link_lost += link_lost_before
        if len(self._items) >= self.capacity:
            self.dropped += 1
            self._pending_dropped += 1
            self._pending_link += link_lost_before
            return
        link = self._pending_link + link_lost_before
        dropped = self._pending_dropped
        if (link or dropped) and self._last_tick is not None:
            sample = sample._replace(
                gap=Gap(
                    sample.board, self._last_tick + period_ticks, sample.tick - period_ticks, link, dropped
                ),
            )
        self._pending_link = self._pending_dropped = 0
        self._last_tick = sample.tick
        self._items.append(sample)
        self._ready.set()

    def end(self, error: BaseException | None = None) -> None:
        """No more samples will come; after the queue drains the iterator stops or raises ``error``."""
        if not self._ended:
            self._ended = True
            self._error = error
            self._ready.set()

    # --- consumer side ----------------------------------------------------------------------------------
    def __aiter__(self) -> TelemetryStream:
        return self

    async def __anext__(self) -> TelemetrySample:
        while not self._items:
            if self._ended:
                if self._error is not None:
                    raise self._error
                raise StopAsyncIteration
            self._ready.clear()
            await self._ready.wait()
        self.delivered += 1
        return self._items.popleft()

    async def get(self, timeout: float | None = None) -> TelemetrySample:
        """The next sample; ``TimeoutError`` after ``timeout`` s, ``StopAsyncIteration`` at the end."""
        return await asyncio.wait_for(self.__anext__(), timeout)

    def get_nowait(self) -> TelemetrySample | None:
        """The next queued sample, or None if none is queued."""
        if not self._items:
            return None
        self.delivered += 1
        return self._items.popleft()

    @property
    def queued(self) -> int:
        """Samples waiting in the queue."""
        return len(self._items)

    def close(self) -> None:
        """Unsubscribe; queued samples are discarded."""
        self.end()
        self._items.clear()
        if self._on_close is not None:
            self._on_close(self)
            self._on_close = None

    async def __aenter__(self) -> TelemetryStream:
        return self

    async def __aexit__(self, *exc: object) -> None:
        self.close()
