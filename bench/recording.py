"""Recording a run: the store first, then every view.

:class:`RecordStream` is the one stream of records (:mod:`bench.records`) that views subscribe to: the MQTT
view, a dashboard, a progress display. :class:`RunRecorder` records one run: every record is written to the
run's database (the record of truth) and only then published to the stream. A view can never hold a record
the store lacks, nothing in control or logging waits on a view, and a view that raises is logged and
counted while the store and the other views go on. A store error, by contrast, propagates: it fails the run.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from bench.records import Gap, Record, RunEvent, TelemetrySample
from protocol.constants import FaultBit

log = logging.getLogger(__name__)

Subscriber = Callable[[Record], None]
"""A view: called with each record, must return at once and never block."""


@dataclass
class _Subscription:
    callback: Subscriber
    name: str
    errors: int = 0


class RecordStream:
    """The subscribers of the record stream, called in subscription order for each published record."""

    def __init__(self) -> None:
        self._subscriptions: list[_Subscription] = []

    def subscribe(self, callback: Subscriber, name: str | None = None) -> Callable[[], None]:
        """Add a view; returns the function that removes it."""
        subscription = _Subscription(callback, name or getattr(callback, "__qualname__", repr(callback)))
        self._subscriptions.append(subscription)

        def unsubscribe() -> None:
            if subscription in self._subscriptions:
                self._subscriptions.remove(subscription)

        return unsubscribe

    def publish(self, record: Record) -> None:
        """Hand ``record`` to every view. A view that raises is logged (its first error in full) and counted;
        the record still reaches the views after it."""
        for subscription in self._subscriptions:
            try:
                subscription.callback(record)
            except Exception:
                subscription.errors += 1
                if subscription.errors == 1:
                    log.exception("view %s failed on a %s; it keeps receiving records", subscription.name,
                                  type(record).__name__)  # fmt: skip

    @property
    def errors(self) -> dict[str, int]:
        """Errors raised so far, by view name."""
        return {s.name: s.errors for s in self._subscriptions}

    def __len__(self) -> int:
        return len(self._subscriptions)


class RecordWriter(Protocol):
    """What a recorder writes to: the run database's writer (:class:`bench.store.SampleWriter`)."""

    def add(self, sample: TelemetrySample) -> None:
        """Queue a sample and the gap it carries."""

    def add_gap(self, gap: Gap) -> None:
        """Queue a gap that no sample carries."""

    def add_event(self, event: RunEvent) -> None:
        """Queue a run event."""


@dataclass
class RecordCounts:
    """What a recorder has recorded."""

    samples: int = 0
    gaps: int = 0
    lost_samples: int = 0
    last_tick: int | None = None
    first_fault: dict[str, Any] | None = None


@dataclass
class RunRecorder:
    """Records one run into ``writer``, then publishes each record to ``stream``.

    ``start_tick`` / ``end_tick`` bound the record window (device ticks, end exclusive; None = unbounded):
    samples before the window are ignored and a gap reaching into it is cut at its start, so the run's
    samples plus its counted gaps cover exactly the window. ``period_ticks`` is the telemetry period.
    """

    writer: RecordWriter
    stream: RecordStream | None = None
    start_tick: int | None = None
    end_tick: int | None = None
    period_ticks: int = 1
    tick_s: float = 0.01
    counts: RecordCounts = field(default_factory=RecordCounts)
    _closed: bool = field(default=False, init=False)
    """The window's end was seen: nothing more belongs to it."""

    def offer(self, sample: TelemetrySample) -> bool:
        """Record ``sample`` if it falls in the window; True once the window's last sample has arrived."""
        start, end = self.start_tick, self.end_tick
        tick = sample.tick
        if start is not None and tick < start:
            return False
        if end is None or tick < end:
            gap = sample.gap
            if gap is not None and start is not None and gap.first_tick < start:
                sample = sample._replace(gap=self._clip(gap, start))
            self._record_sample(sample)
        elif not self._closed and sample.gap is not None:
            # the first sample after the window: the window's last samples were lost on the way; the part
            # of its gap inside the window is the window's tail
            self._record_tail(sample.gap, end)
        if end is not None and tick >= end - self.period_ticks:
            self._closed = True
            return True
        return False

    def _record_tail(self, gap: Gap, end: int) -> None:
        first = gap.first_tick if self.start_tick is None else max(gap.first_tick, self.start_tick)
        final = min(gap.last_tick, end - self.period_ticks)
        if first > final:
            return
        inside = (final - first) // self.period_ticks + 1
        dropped = min(gap.dropped, inside)
        self.gap(gap._replace(first_tick=first, last_tick=final, link_lost=inside - dropped, dropped=dropped))

    def _clip(self, gap: Gap, start: int) -> Gap | None:
        """The part of ``gap`` inside the window (None if none): consumer drops count first."""
        if gap.last_tick < start:
            return None
        inside = (gap.last_tick - start) // self.period_ticks + 1
        dropped = min(gap.dropped, inside)
        return gap._replace(first_tick=start, link_lost=inside - dropped, dropped=dropped)

    def _record_sample(self, sample: TelemetrySample) -> None:
        counts = self.counts
        self.writer.add(sample)  # the record of truth first (it stores the sample's gap too)
        gap = sample.gap
        if gap is not None:
            counts.gaps += 1
            counts.lost_samples += gap.lost_samples
        counts.samples += 1
        counts.last_tick = sample.tick
        if sample.faults and counts.first_fault is None:
            start = self.start_tick if self.start_tick is not None else sample.tick
            counts.first_fault = {
                "tick": sample.tick,
                "time_s": (sample.tick - start) * self.tick_s,
                "faults": [f.name for f in FaultBit if f & sample.faults],
            }
        if self.stream is not None:
            self.stream.publish(sample)  # a view sees the gap before it as sample.gap

    def gap(self, gap: Gap) -> None:
        """Record a gap that no later sample carries (the window's last samples never came); views get it as
        a record of its own."""
        self.writer.add_gap(gap)
        self.counts.gaps += 1
        self.counts.lost_samples += gap.lost_samples
        if self.stream is not None:
            self.stream.publish(gap)

    def tail_gap(self, board: int) -> None:
        """The window ended without its last samples: record them as a link gap."""
        if self.start_tick is None or self.end_tick is None:
            return
        last = self.counts.last_tick
        first = self.start_tick if last is None else last + self.period_ticks
        final = self.end_tick - self.period_ticks
        if first > final:
            return
        self.gap(Gap(board, first, final, (final - first) // self.period_ticks + 1, 0))

    def event(self, event: RunEvent) -> None:
        """Record a run event in the run's database, then publish it."""
        self.writer.add_event(event)
        if self.stream is not None:
            self.stream.publish(event)
