"""The publisher against a real mosquitto: order, batching, availability and last will, a broker that is
away at start (oldest telemetry dropped and counted, the newest delivered, state restored)."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest

from bench.mqtt.backoff import Backoff
from bench.mqtt.payloads import decode_telemetry
from bench.mqtt.publisher import MqttPublisher
from bench.mqtt.settings import parse_mqtt_url
from bench.mqtt.sink import MqttSink, attach_mqtt
from bench.mqtt.topics import Topics
from bench.records import TelemetrySample, run_event


def synthetic(board: int, tick: int) -> TelemetrySample:
    return TelemetrySample(board, tick, tick * 0.01, -tick * 0.5, tick % 255, 100.0, 2, 1, 0, tick % 256)


async def test_every_sample_arrives_in_order_in_batches(mqtt_broker, collector) -> None:
    sub = await collector("pneumo/v1/order/#")
    async with await attach_mqtt(mqtt_broker.url, bench_id="order", batch_samples=10) as sink:
        for tick in range(1, 506):
            for board in (0x10, 0x11):
                sink.sample(synthetic(board, tick))
        sink.event(run_event("experiment_finished", experiment="synthetic", boards=[0x10, 0x11]))
        await sub.wait_for(lambda: len(sub.on("/events")) == 1, what="the finished event")
    for board in ("0x10", "0x11"):
        batches = [decode_telemetry(p) for p in sub.on(f"/{board}/telemetry")]
        assert [b.batch_seq for b in batches] == list(range(51))
        assert [len(b.samples) for b in batches] == [10] * 50 + [5]  # the last one flushed by the event
        ticks = [r.tick for b in batches for r in b.samples]
        assert ticks == list(range(1, 506))
        assert all(r.position_mm == pytest.approx(r.tick * 0.01) for b in batches for r in b.samples)
    topics = [t for t, _, _ in sub.messages]
    assert max(i for i, t in enumerate(topics) if t.endswith("/telemetry")) < topics.index(
        "pneumo/v1/order/events"
    )
    state = json.loads(sub.on("/0x10/state")[-1])
    assert (state["mode"], state["setpoint"]) == ("position", 100.0)


async def test_online_retained_then_offline_on_clean_close(mqtt_broker, collector) -> None:
    sink = await attach_mqtt(mqtt_broker.url, bench_id="avail")
    assert await sink.publisher.wait_connected(10)
    late = await collector("pneumo/v1/avail/availability")  # subscribes after: gets the retained value
    await late.wait_for(lambda: late.messages != [], what="retained availability")
    assert late.messages[0][1:] == (b"online", True)
    stats = await sink.close()
    await late.wait_for(lambda: late.on("availability")[-1:] == [b"offline"], what="offline after close")
    assert stats.unsent_at_close == 0 and stats.dropped_batches == 0


BENCH_PROCESS = textwrap.dedent(
    """
    import asyncio, sys
    from bench.mqtt.sink import attach_mqtt

    async def main():
        sink = await attach_mqtt(sys.argv[1], bench_id="will")
        await sink.publisher.wait_connected(10)
        print("connected", flush=True)
        await asyncio.Event().wait()

    asyncio.run(main())
    """
)


async def test_last_will_says_offline_when_the_bench_process_dies(mqtt_broker, collector) -> None:
    sub = await collector("pneumo/v1/will/availability")
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    proc = subprocess.Popen(
        [sys.executable, "-c", BENCH_PROCESS, mqtt_broker.url], stdout=subprocess.PIPE, env=env, text=True
    )
    try:
        line = await asyncio.wait_for(asyncio.to_thread(proc.stdout.readline), 30)
        assert line.strip() == "connected"
        await sub.wait_for(lambda: b"online" in sub.on("availability"), what="online")
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
        await sub.wait_for(lambda: sub.on("availability")[-1] == b"offline", what="the last will")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        proc.stdout.close()


async def test_broker_away_at_start_drops_oldest_telemetry_counts_it_and_recovers(
    collector, tcp_proxy
) -> None:
    """The bench starts while its broker is unreachable: producing never waits, the queue keeps the newest
    batches, the counts say how many were dropped, and after the broker comes back the subscriber gets
    availability, the retained state, the newest batches (batch_seq shows the gap) and the stats."""
    sub = await collector("pneumo/v1/away/#")
    topics = Topics("away")
    publisher = MqttPublisher(
        parse_mqtt_url(tcp_proxy.url), topics, capacity=12, backoff=Backoff(0.05, 0.2, 2.0, 0.0)
    )
    sink = await MqttSink(publisher, batch_samples=10).start()
    for tick in range(1000):  # 100 batches for a queue of 12 messages
        sink.sample(synthetic(0x10, tick))
    queued = publisher.stats()
    assert queued.connected is False and queued.queued == 12
    assert queued.dropped_batches >= 100 - 12 and queued.dropped_samples == 10 * queued.dropped_batches
    async with asyncio.timeout(10):
        while publisher.stats().connection_failures < 2:  # it keeps trying while the broker is away
            await asyncio.sleep(0.01)
    await tcp_proxy.start()
    assert await publisher.wait_connected(10)
    await sub.wait_for(lambda: b"online" in sub.on("availability"), what="online")

    # Everything still queued goes out now; nothing more is produced, so the counts are final once the
    # stats on the broker say the queue is empty.
    def drained() -> bool:
        return any(json.loads(p)["connected"] and json.loads(p)["queued"] == 0 for p in sub.on("/stats"))

    await sub.wait_for(drained, what="stats reporting an empty queue")
    seqs = [decode_telemetry(p).batch_seq for p in sub.on("/telemetry")]
    dropped = publisher.stats().dropped_batches
    assert dropped >= queued.dropped_batches
    assert seqs == list(range(dropped, 100)), "the NEWEST batches are kept, in order"
    assert json.loads(sub.on("/stats")[-1])["dropped_batches"] == dropped
    assert json.loads(sub.on("/0x10/state")[-1])["mode"] == "position"
    final = await sink.close()
    assert final.connects == 1 and final.connection_failures >= 2


async def test_state_follows_the_telemetry_without_flooding(mqtt_broker, collector) -> None:
    sub = await collector("pneumo/v1/state/0x10/state")
    async with await attach_mqtt(mqtt_broker.url, bench_id="state") as sink:
        for tick in range(200):  # excitation-like: the setpoint changes every sample
            sink.sample(TelemetrySample(0x10, tick, 1.0, 0.0, tick, float(tick), 5, 1, 0, tick % 256))
    await sub.wait_for(
        lambda: [json.loads(p)["setpoint"] for p in sub.on("/state")][-1:] == [199.0], what="the last state"
    )
    states = [json.loads(p) for p in sub.on("/state")]
    assert states[-1]["mode"] == "excitation" and states[-1]["tick"] == 199
    assert len(states) < 20, "state is rate-limited, not one message per changed sample"
