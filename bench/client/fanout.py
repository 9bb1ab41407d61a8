"""The telemetry fan-out: frames from the one reader, to every subscribed consumer of each board.

Runs in the reader's callback; it never awaits, so a slow consumer can only fill its own queue (and have
its samples dropped and counted there). It also remembers the newest device tick seen, so that code
waiting for device time (``run_until_tick``) needs no polling while the stream runs.
"""

from __future__ import annotations

import asyncio
import heapq
import itertools
from collections.abc import Iterable
from dataclasses import dataclass, field

from bench.client.loss import BoardTickTracker, FrameSequenceTracker
from bench.client.stream import TELEMETRY_QUEUE_SAMPLES, TelemetryStream
from bench.records import TelemetrySample


@dataclass
class TelemetryStats:
    """Counters of the stream since the client connected (kept across reconfigurations)."""

    frames_received: int = 0
    frames_lost: int = 0
    samples_received: dict[int, int] = field(default_factory=dict)
    samples_lost: dict[int, int] = field(default_factory=dict)
    consumer_dropped: dict[int, int] = field(default_factory=dict)
    tick_restarts: int = 0


class TelemetryHub:
    """Fans telemetry out to per-board :class:`TelemetryStream` s and tracks losses and device time."""

    def __init__(self) -> None:
        self._streams: dict[int, list[TelemetryStream]] = {}
        self._frames = FrameSequenceTracker()
        self._ticks = BoardTickTracker()
        self._received: dict[int, int] = {}
        self._dropped_by_closed: dict[int, int] = {}
        self.period_ticks: int = 0
        self.latest_tick: int | None = None
        self._waiters: list[tuple[int, int, asyncio.Future[int]]] = []
        self._order = itertools.count()
        self._error: BaseException | None = None

    # --- configuration --------------------------------------------------------------------------------
    def set_period(self, period_ticks: int) -> None:
        """The stream now runs every ``period_ticks`` ticks (0 = off); the expected sequence and ticks
        restart, the loss totals are kept."""
        self.period_ticks = period_ticks
        self._frames.reset()
        self._ticks.restart(period_ticks)

    def subscribe(self, board: int, capacity: int = TELEMETRY_QUEUE_SAMPLES) -> TelemetryStream:
        """A new consumer of ``board``'s samples, from now on."""
        stream = TelemetryStream(board, capacity=capacity, on_close=self._unsubscribe)
        if self._error is not None:
            stream.end(self._error)
        self._streams.setdefault(board, []).append(stream)
        return stream

    def _unsubscribe(self, stream: TelemetryStream) -> None:
        streams = self._streams.get(stream.board, [])
        if stream in streams:
            streams.remove(stream)
            board = stream.board
            self._dropped_by_closed[board] = self._dropped_by_closed.get(board, 0) + stream.dropped

    # --- reader side ----------------------------------------------------------------------------------
    def publish(self, sequence: int, tick: int, samples: Iterable[TelemetrySample]) -> None:
        """One telemetry frame: its sequence number, its device tick, its board-samples."""
        self._frames.observe(sequence)
        period = self.period_ticks if self.period_ticks > 0 else 1
        for sample in samples:
            board = sample.board
            self._received[board] = self._received.get(board, 0) + 1
            lost = self._ticks.observe(board, sample.tick)
            for stream in self._streams.get(board, ()):
                stream.offer(sample, lost, period)
        self.note_tick(tick + 1)  # a sample taken during tick T means T + 1 ticks have run

    def note_tick(self, tick: int) -> None:
        """The device's TICK (ticks run) is at least ``tick`` (from telemetry or a reply); wake whoever
        waits for it."""
        if self.latest_tick is None or tick > self.latest_tick:
            self.latest_tick = tick
        while self._waiters and self._waiters[0][0] <= tick:
            _, _, future = heapq.heappop(self._waiters)
            if not future.done():
                future.set_result(tick)

    def end(self, error: BaseException | None) -> None:
        """The link ended: every stream and tick waiter ends (with ``error`` if the device went away)."""
        self._error = error
        for streams in self._streams.values():
            for stream in streams:
                stream.end(error)
        for _, _, future in self._waiters:
            if not future.done():
                if error is None:
                    future.cancel()
                else:
                    future.set_exception(error)
        self._waiters.clear()

    # --- device time ------------------------------------------------------------------------------------
    def tick_reached(self, tick: int) -> asyncio.Future[int]:
        """A future resolved once the device's TICK (ticks run) is known to be >= ``tick``."""
        future: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        if self._error is not None:
            future.set_exception(self._error)
        elif self.latest_tick is not None and self.latest_tick >= tick:
            future.set_result(self.latest_tick)
        else:
            heapq.heappush(self._waiters, (tick, next(self._order), future))
        return future

    def stats(self) -> TelemetryStats:
        """A snapshot of the counters."""
        dropped = dict(self._dropped_by_closed)
        for board, streams in self._streams.items():
            dropped[board] = dropped.get(board, 0) + sum(s.dropped for s in streams)
        return TelemetryStats(
            frames_received=self._frames.frames_received,
            frames_lost=self._frames.frames_lost,
            samples_received=dict(self._received),
            samples_lost=dict(self._ticks.lost),
            consumer_dropped=dropped,
            tick_restarts=self._ticks.restarts,
        )
