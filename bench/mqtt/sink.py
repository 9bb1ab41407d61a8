"""The bench's MQTT view: a subscriber of the record stream (:meth:`MqttSink.on_record`); it never waits.

:func:`attach_mqtt` starts one for ``campaign run --mqtt URL``, which subscribes it to the campaign's record
stream; the bridge service subscribes its own the same way. Every method except :meth:`MqttSink.start` /
:meth:`MqttSink.close` is synchronous and returns at once: samples are batched here and queued in the
publisher's bounded queue (oldest telemetry dropped first when the broker is away). Call them from the
event loop's thread (the batcher is guarded by a lock, so another thread works too).
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from collections.abc import Mapping
from types import TracebackType
from typing import Any

from bench.mqtt.batcher import Batcher
from bench.mqtt.payloads import (
    TelemetryBatch,
    encode_descriptor,
    encode_event,
    encode_meta,
    encode_state,
    encode_telemetry,
)
from bench.mqtt.publisher import CLOSE_FLUSH_TIMEOUT_S, QUEUE_MESSAGES, MqttPublisher, PublisherStats
from bench.mqtt.settings import default_client_id, parse_mqtt_url
from bench.mqtt.topics import DEFAULT_BENCH_ID, QOS_CONTROL, QOS_TELEMETRY, Topics
from bench.records import Gap, Record, RunEvent, TelemetrySample
from protocol.constants import Mode

BATCH_SAMPLES: int = 10
"""Telemetry samples per message (10 at 100 Hz = 10 messages/s per board)."""

BATCH_MAX_AGE_S: float = 0.02
"""A batch is sent at :data:`BATCH_SAMPLES` samples or when its first sample is this old (host time),
whichever comes first: at 100 Hz a sample then waits at most 20 ms for its batch, not the 90 ms a batch of
10 takes to fill."""

FLUSH_INTERVAL_S: float = 0.05
"""How often the sink wakes when no sample waits, to publish state changes held back by
:data:`STATE_MIN_INTERVAL_S`. A waiting batch wakes it at its own deadline."""

STATE_MIN_INTERVAL_S: float = 0.2
"""A board's retained state is re-published at most this often (the setpoint of excitation mode changes
every few ticks); the last change is always published."""


def mode_name(code: int) -> str:
    """``position`` for MODE code 2; ``unknown`` for a code the protocol does not define."""
    try:
        return Mode(code).name.lower()
    except ValueError:
        return "unknown"


class MqttSink:
    """Batches telemetry per board and publishes board metadata, state and events (module docstring).

    The retained ``state`` topic of a board is refreshed when its mode, setpoint or faults change in the
    telemetry (at most every :data:`STATE_MIN_INTERVAL_S`; the latest change always goes out), and whenever
    :meth:`board_state` adds fields (e.g. ``commands_enabled``).
    """

    def __init__(
        self,
        publisher: MqttPublisher,
        *,
        batch_samples: int = BATCH_SAMPLES,
        batch_max_age_s: float = BATCH_MAX_AGE_S,
        flush_interval_s: float = FLUSH_INTERVAL_S,
    ) -> None:
        self.publisher = publisher
        self.topics = publisher.topics
        self._bench = self.topics.bench_id
        self._batcher = Batcher(self._bench, batch_samples, batch_max_age_s)
        self._lock = threading.Lock()
        self._flush_interval_s = flush_interval_s
        self._flusher: asyncio.Task[None] | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._loop_thread: int | None = None
        self._wake = asyncio.Event()
        self._flusher_idle = False
        self._closing = False
        self._state_key: dict[int, tuple[int, float, int]] = {}
        self._state_sent_s: dict[int, float] = {}
        self._state_dirty: set[int] = set()
        self._state_extra: dict[int, dict[str, Any]] = {}
        self._last_sample: dict[int, TelemetrySample] = {}
        self.samples_in = 0
        self.batches_out = 0

    @property
    def bench_id(self) -> str:
        return self._bench

    # -- producer API (never waits) ------------------------------------------------------------------

    def on_record(self, record: Record) -> None:
        """The record stream's callback: samples are batched, a lone gap is carried by the next batch,
        events are published."""
        if isinstance(record, TelemetrySample):
            self.sample(record)
        elif isinstance(record, RunEvent):
            self.event(record)
        elif isinstance(record, Gap):
            with self._lock:
                self._batcher.note_lost(record.board, record.lost_samples)

    def sample(self, sample: TelemetrySample) -> None:
        """One telemetry sample of one board (the gap before it, if any, counts as lost)."""
        gap = sample.gap
        lost = gap.lost_samples if gap is not None else 0
        now = time.monotonic()
        with self._lock:
            self.samples_in += 1
            batch = self._batcher.add(sample.board, sample, now, lost_before=lost)
            self._last_sample[sample.board] = sample
            key = (sample.mode, sample.setpoint, sample.faults)
            if self._state_key.get(sample.board) != key:
                self._state_key[sample.board] = key
                self._state_dirty.add(sample.board)
            due = sample.board in self._state_dirty and self._state_due(sample.board, now)
            wake = batch is None and self._flusher_idle
            if wake:
                self._flusher_idle = False
        if wake:
            self._wake_flusher()
        if batch is not None:
            self._send_batch(batch)
        if due:
            self._publish_state(sample.board)

    def board_meta(self, board: int, meta: Mapping[str, Any]) -> None:
        """Retained metadata of a board (identity, firmware, registers at start, ...)."""
        self.publisher.publish(
            self.topics.meta(board), encode_meta(self._bench, board, meta), qos=QOS_CONTROL, retain=True
        )

    def board_state(self, board: int, fields: Mapping[str, Any]) -> None:
        """Add or change fields of a board's retained state (kept for later refreshes) and publish it."""
        with self._lock:
            self._state_extra.setdefault(board, {}).update(fields)
        self._publish_state(board)

    def event(self, event: RunEvent) -> None:
        """A campaign or run event (:func:`bench.records.run_event`).

        Partly filled telemetry batches are sent first, so a subscriber that sees ``experiment_finished``
        has been sent every sample before it.
        """
        self.flush()
        self.publisher.publish(self.topics.events, encode_event(self._bench, event), qos=QOS_CONTROL)

    def flush(self) -> None:
        """Send every partly filled batch and any state change not yet published, now."""
        with self._lock:
            batches = self._batcher.flush_all()
            dirty = sorted(self._state_dirty)
        for batch in batches:
            self._send_batch(batch)
        for board in dirty:
            self._publish_state(board)

    def stats(self) -> PublisherStats:
        return self.publisher.stats()

    # -- lifecycle -----------------------------------------------------------------------------------

    async def start(self) -> MqttSink:
        """Connect; the record descriptor is the first message queued, retained, so it precedes the stream."""
        await self.publisher.start()
        self.publisher.publish(
            self.topics.descriptor, encode_descriptor(self._bench), qos=QOS_CONTROL, retain=True
        )
        if self._flusher is None:
            self._loop = asyncio.get_running_loop()
            self._loop_thread = threading.get_ident()
            self._flusher = self._loop.create_task(self._flush_stale(), name="mqtt-flush")
        return self

    async def close(self, flush_timeout_s: float = CLOSE_FLUSH_TIMEOUT_S) -> PublisherStats:
        """Flush the batches, drain the queue (bounded by ``flush_timeout_s``), go ``offline``."""
        if self._flusher is not None:
            # Python 3.11's asyncio.wait_for can swallow a cancellation that races with its result (fixed in
            # 3.12): the flag ends the flusher's loop whatever happens to the cancellation.
            self._closing = True
            self._wake.set()
            self._flusher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._flusher
            self._flusher = None
        self.flush()
        return await self.publisher.close(flush_timeout_s)

    async def __aenter__(self) -> MqttSink:
        return await self.start()

    async def __aexit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    # -- internals -----------------------------------------------------------------------------------

    def _send_batch(self, batch: TelemetryBatch) -> None:
        self.batches_out += 1
        self.publisher.publish(
            self.topics.telemetry(batch.board),
            encode_telemetry(batch),
            qos=QOS_TELEMETRY,
            samples=len(batch.samples),
        )

    def _state_due(self, board: int, now: float) -> bool:
        return now - self._state_sent_s.get(board, -STATE_MIN_INTERVAL_S) >= STATE_MIN_INTERVAL_S

    def _publish_state(self, board: int) -> None:
        with self._lock:
            self._state_dirty.discard(board)
            self._state_sent_s[board] = time.monotonic()
            state: dict[str, Any] = {"time": time.time()}
            row = self._last_sample.get(board)
            if row is not None:
                state.update(
                    mode=mode_name(row.mode),
                    mode_code=row.mode,
                    setpoint=row.setpoint,
                    status=row.status,
                    faults=row.faults,
                    tick=row.tick,
                )
            state.update(self._state_extra.get(board, {}))
        self.publisher.publish(
            self.topics.state(board), encode_state(self._bench, board, state), qos=QOS_CONTROL, retain=True
        )

    def _wake_flusher(self) -> None:
        """A batch started while the flusher slept its idle interval: wake it for the batch's deadline."""
        loop = self._loop
        if loop is None:
            return
        if threading.get_ident() == self._loop_thread:
            self._wake.set()
        else:
            with contextlib.suppress(RuntimeError):  # the loop is closing: close() flushes what is left
                loop.call_soon_threadsafe(self._wake.set)

    async def _flush_stale(self) -> None:
        while not self._closing:
            with self._lock:
                due_s = self._batcher.next_due_s()
                self._flusher_idle = due_s is None
                self._wake.clear()
            if due_s is None:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(self._wake.wait(), self._flush_interval_s)
            else:
                await asyncio.sleep(max(0.0, due_s - time.monotonic()))
            now = time.monotonic()
            with self._lock:
                batches = self._batcher.flush_stale(now)
                due = [b for b in sorted(self._state_dirty) if self._state_due(b, now)]
            for batch in batches:
                self._send_batch(batch)
            for board in due:
                self._publish_state(board)


async def attach_mqtt(
    url: str,
    *,
    bench_id: str = DEFAULT_BENCH_ID,
    client_id: str | None = None,
    batch_samples: int = BATCH_SAMPLES,
    queue_capacity: int = QUEUE_MESSAGES,
) -> MqttSink:
    """Validate ``url`` (raises ``MqttUrlError`` / ``TopicError`` naming what is wrong, before anything
    runs), start publishing in the background and return the sink. Never waits for the broker.

    The caller owns the sink: ``await sink.close()`` at the end, or ``async with await attach_mqtt(...)``.
    """
    topics = Topics(bench_id)
    settings = parse_mqtt_url(url, client_id=client_id)
    if settings.client_id is None:
        settings = settings.with_client_id(default_client_id(bench_id))
    publisher = MqttPublisher(settings, topics, capacity=queue_capacity)
    return await MqttSink(publisher, batch_samples=batch_samples).start()
