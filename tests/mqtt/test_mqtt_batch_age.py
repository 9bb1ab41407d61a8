"""A telemetry batch leaves at its sample count or when its first sample is BATCH_MAX_AGE_S old, whichever
comes first; the sink's flusher wakes at the batch's deadline, not at a polling interval."""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any

from bench.mqtt.batcher import Batcher
from bench.mqtt.payloads import decode_telemetry
from bench.mqtt.sink import BATCH_MAX_AGE_S, BATCH_SAMPLES, MqttSink
from bench.mqtt.topics import Topics
from bench.records import TelemetrySample

IDLE_S = 5.0
"""The flusher's idle interval in these tests: far longer than the age limit."""


def row(tick: int, board: int = 0x10) -> TelemetrySample:
    return TelemetrySample(board, tick, 1.0, 2.0, 3, 4.0, 2, 0, 0, tick % 256)


class RecordingPublisher:
    """The publisher's producer side, recording when each telemetry message was queued."""

    def __init__(self) -> None:
        self.topics = Topics("age")
        self.telemetry: list[tuple[float, Any]] = []

    def publish(
        self, topic: str, payload: bytes, *, qos: int = 1, retain: bool = False, samples: int = 0
    ) -> None:
        if samples:
            self.telemetry.append((time.monotonic(), decode_telemetry(payload)))

    async def start(self) -> None:
        return None

    async def close(self, flush_timeout_s: float = 0.0) -> Any:
        return None


def test_batcher_reports_the_deadline_of_its_oldest_batch() -> None:
    b = Batcher("lab", batch_samples=10, max_age_s=0.02)
    assert b.next_due_s() is None
    b.add(0x11, row(0, 0x11), now_s=5.0)
    b.add(0x10, row(0), now_s=4.0)
    b.add(0x10, row(1), now_s=4.5)
    assert b.next_due_s() == 4.02
    b.flush_stale(now_s=4.03)
    assert b.next_due_s() == 5.02


def test_the_default_age_limit_is_the_20_ms_that_keeps_latency_low() -> None:
    assert BATCH_SAMPLES == 10
    assert BATCH_MAX_AGE_S == 0.02


async def test_a_lone_sample_leaves_at_the_age_limit_not_at_a_poll() -> None:
    publisher = RecordingPublisher()
    # An idle interval far longer than the age limit: only the batch's own deadline can send it before
    # half of it has passed (a bound a loaded machine keeps, unlike the age limit plus a few ms)
    sink = await MqttSink(publisher, flush_interval_s=IDLE_S).start()  # type: ignore[arg-type]
    try:
        await asyncio.sleep(0.05)  # the flusher is asleep on its idle interval
        added = time.monotonic()
        sink.sample(row(0))
        while not publisher.telemetry and time.monotonic() - added < IDLE_S / 2:
            await asyncio.sleep(0.002)
        (sent_at, batch), *_ = publisher.telemetry
        assert [s.tick for s in batch.samples] == [0]
        assert BATCH_MAX_AGE_S <= sent_at - added < IDLE_S / 2
    finally:
        await sink.close()


async def test_a_full_batch_leaves_at_once_and_a_sample_from_another_thread_wakes_the_flusher() -> None:
    publisher = RecordingPublisher()
    sink = await MqttSink(publisher, flush_interval_s=IDLE_S).start()  # type: ignore[arg-type]
    try:
        for tick in range(BATCH_SAMPLES):
            sink.sample(row(tick))
        assert len(publisher.telemetry) == 1 and len(publisher.telemetry[0][1].samples) == BATCH_SAMPLES
        await asyncio.sleep(0.05)
        added = time.monotonic()
        thread = threading.Thread(target=sink.sample, args=(row(100, 0x11),))
        thread.start()
        thread.join()
        while len(publisher.telemetry) < 2 and time.monotonic() - added < IDLE_S / 2:
            await asyncio.sleep(0.002)
        assert len(publisher.telemetry) == 2
        assert publisher.telemetry[1][0] - added < IDLE_S / 2  # woken, not at the idle poll
    finally:
        await sink.close()


async def test_close_right_after_a_burst_returns_and_sends_everything() -> None:
    publisher = RecordingPublisher()
    sink = await MqttSink(publisher).start()  # type: ignore[arg-type]
    await asyncio.sleep(0.01)  # the flusher waits for a batch to start
    for tick in range(2005):  # never yields: the flusher's wake and its cancellation meet in close()
        sink.sample(row(tick))
    await asyncio.wait_for(sink.close(), 2.0)
    assert sum(len(b.samples) for _, b in publisher.telemetry) == 2005
