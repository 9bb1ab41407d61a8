"""MQTT view: sustained publish rate and device-tick-to-subscriber latency, 8 boards at 100 Hz.

(1) Real time, end to end: the built-in emulator (subprocess, pty, 8 boards, real time, 100 Hz telemetry),
    the bench client, ``run_bridge`` (the product path, batches of 10 samples, SQLite log off) and a local
    mosquitto; a plain aiomqtt subscriber in ANOTHER process timestamps every sample it receives. The
    device time of a sample is reconstructed on the shared monotonic clock as t0 + tick * Ts, with t0 the
    lower envelope of (host receive time - tick * Ts) over the run (the least-delayed sample bounds the
    device clock, error = the smallest pty latency). Latency = subscriber time - device time of the tick.
    Baseline in the same run: the same latency measured at the bench client (device tick to host, no MQTT).
    lost_samples = samples the bench received that the subscriber did not.
(2) Capacity: synthetic samples pushed through ``MqttSink`` as fast as the publisher sends them, against
    the baseline of a raw aiomqtt publish loop of the same pre-encoded batches (no queue, no batching).

Usage: ``python benchmarks/bench_mqtt.py [--quick] [--seconds S] [--batch N]``. The last line is one JSON
object with ``boards``, ``samples_per_s``, ``p50_latency_ms``, ``p99_latency_ms``, ``lost_samples``.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

import aiomqtt  # noqa: E402

from bench.client import BoardClient, TelemetrySample  # noqa: E402
from bench.launcher import start_builtin_emulator  # noqa: E402
from bench.mqtt.bridge import BridgeOptions, run_bridge  # noqa: E402
from bench.mqtt.connection import NO_DELAY  # noqa: E402
from bench.mqtt.payloads import TelemetryBatch, encode_telemetry  # noqa: E402
from bench.mqtt.publisher import MqttPublisher  # noqa: E402
from bench.mqtt.settings import parse_mqtt_url  # noqa: E402
from bench.mqtt.sink import BATCH_MAX_AGE_S, MqttSink  # noqa: E402
from bench.mqtt.topics import Topics  # noqa: E402
from protocol.constants import Mode  # noqa: E402

BOARDS = 8
SECONDS = 20.0
QUICK_SECONDS = 5.0
CAPACITY_SAMPLES = 40_000
QUICK_CAPACITY_SAMPLES = 8_000
BATCH = 10
BENCH_ID = "benchmark"
LOOPBACK = "127.0.0.1"
MOSQUITTO = ("/usr/sbin/mosquitto", "/usr/local/sbin/mosquitto")
BROKER_START_S = 10.0
SUBSCRIBER_READY_S = 30.0
SUBSCRIBER_TAIL_S = 5.0
MS = 1000.0
BROKER_TCP_NODELAY = "true"
"""mosquitto's ``set_tcp_nodelay`` (default false): with Nagle on, the broker-to-subscriber hop adds about
10-20 ms to the p50 here. docs/mqtt.md recommends it for dashboards that care about latency."""

SUBSCRIBER = textwrap.dedent(
    """
    import asyncio, json, sys, time
    import aiomqtt

    async def main(port, topic, done_topic):
        seen = []
        async with aiomqtt.Client("127.0.0.1", port) as client:
            await client.subscribe(topic)
            await client.subscribe(done_topic)
            print("ready", flush=True)
            async for message in client.messages:
                now = time.monotonic()
                if message.topic.matches(done_topic):
                    if b"experiment_finished" in message.payload:
                        break
                    continue
                body = json.loads(message.payload)
                board = int(body["board"], 16)
                seen.extend((board, s["tick"], now) for s in body["samples"])
        json.dump(seen, sys.stdout)

    asyncio.run(main(int(sys.argv[1]), sys.argv[2], sys.argv[3]))
    """
)


@contextlib.contextmanager
def mosquitto(workdir: Path) -> Iterator[int]:
    """A mosquitto on a free loopback port (config in ``workdir``); yields the port."""
    binary = shutil.which("mosquitto") or next((p for p in MOSQUITTO if os.access(p, os.X_OK)), None)
    if binary is None:
        raise SystemExit("bench_mqtt: mosquitto is not installed (apt-get install mosquitto)")
    with socket.socket() as sock:
        sock.bind((LOOPBACK, 0))
        port = sock.getsockname()[1]
    config = workdir / "mosquitto.conf"
    config.write_text(
        f"listener {port} {LOOPBACK}\nallow_anonymous true\npersistence false\n"
        f"set_tcp_nodelay {BROKER_TCP_NODELAY}\n"
    )
    proc = subprocess.Popen([binary, "-c", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + BROKER_START_S
    try:
        while True:
            with contextlib.suppress(OSError), socket.create_connection((LOOPBACK, port), timeout=0.2):
                break
            if time.monotonic() > deadline or proc.poll() is not None:
                raise SystemExit("bench_mqtt: mosquitto did not start")
            time.sleep(0.02)
        yield port
    finally:
        proc.terminate()
        proc.wait(timeout=5)


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0..100)."""
    ordered = sorted(values)
    rank = max(0, min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1))))
    return ordered[rank]


async def realtime(port: int, seconds: float, batch: int) -> dict[str, Any]:
    """Phase (1): latency from device tick to a subscriber in another process, and at the bench."""
    topics = Topics(BENCH_ID)
    sub = await asyncio.create_subprocess_exec(
        sys.executable,
        "-c",
        SUBSCRIBER,
        str(port),
        topics.all_telemetry_filter,
        topics.events,
        stdout=asyncio.subprocess.PIPE,
    )
    assert sub.stdout is not None
    line = await asyncio.wait_for(sub.stdout.readline(), SUBSCRIBER_READY_S)
    assert line.strip() == b"ready", line
    host_rx: dict[tuple[int, int], float] = {}

    async def watch(stream: Any) -> None:
        async for sample in stream:
            host_rx[(sample.board, sample.tick)] = time.monotonic()

    async with (
        start_builtin_emulator(plant="nonlinear", boards=BOARDS, seed=7, speed=1.0) as (url, handle),
        await BoardClient.connect(url) as client,
    ):
        boards = tuple(handle.boards)
        for i, board in enumerate(boards):
            await client.write(board, {"POSITION_SETPOINT": 50.0 + 10.0 * i, "MODE": int(Mode.POSITION)})
        watchers = [asyncio.create_task(watch(client.telemetry(b))) for b in boards]
        start = await client.device_tick()
        wall0 = time.monotonic()
        report = await run_bridge(
            client,
            parse_mqtt_url(f"mqtt://{LOOPBACK}:{port}"),
            BridgeOptions(
                boards=boards,
                bench_id=BENCH_ID,
                until_tick=start + round(seconds / client.tick_s),
                batch_samples=batch,
            ),
        )
        wall = time.monotonic() - wall0
        tick_s = client.tick_s
        for task in watchers:
            task.cancel()
        await asyncio.gather(*watchers, return_exceptions=True)
    out, _ = await asyncio.wait_for(sub.communicate(), SUBSCRIBER_TAIL_S + seconds)
    received = {(b, t): when for b, t, when in json.loads(out)}
    t0 = min(when - tick * tick_s for (_, tick), when in host_rx.items())
    mqtt_ms = [(when - (t0 + tick * tick_s)) * MS for (_, tick), when in received.items()]
    link_ms = [(when - (t0 + tick * tick_s)) * MS for (_, tick), when in host_rx.items()]
    bridged = sum(report.samples.values())
    lost = len(set(host_rx) - set(received))
    assert report.mqtt is not None
    return {
        "boards": len(boards),
        "seconds": wall,
        "bench_samples": bridged,
        "received_samples": len(received),
        "samples_per_s": len(received) / wall,
        "p50_latency_ms": percentile(mqtt_ms, 50),
        "p99_latency_ms": percentile(mqtt_ms, 99),
        "max_latency_ms": max(mqtt_ms),
        "baseline_p50_latency_ms": percentile(link_ms, 50),
        "baseline_p99_latency_ms": percentile(link_ms, 99),
        "lost_samples": lost,
        "dropped_batches": report.mqtt.dropped_batches,
        "link_lost_samples": sum(report.link_lost.values()),
        "messages_published": report.mqtt.published,
    }


def synthetic(board: int, tick: int) -> TelemetrySample:
    return TelemetrySample(board, tick, 100.0 + tick * 1e-3, -5.0, 40, 100.0, 2, 1, 0, tick % 256)


async def capacity(port: int, samples: int, batch: int) -> dict[str, Any]:
    """Phase (2): samples/s through MqttSink flat out, and through a raw aiomqtt publish loop."""
    per_board = samples // BOARDS
    topics = Topics(BENCH_ID + "-capacity")
    url = f"mqtt://{LOOPBACK}:{port}"
    batches = [
        (
            topics.telemetry(board),
            encode_telemetry(
                TelemetryBatch(
                    BENCH_ID,
                    board,
                    seq,
                    0,
                    tuple(synthetic(board, t) for t in range(seq * batch, (seq + 1) * batch)),
                )
            ),
        )
        for seq in range(per_board // batch)
        for board in range(0x10, 0x10 + BOARDS)
    ]
    async with aiomqtt.Client(LOOPBACK, port, socket_options=NO_DELAY) as client:
        raw0 = time.monotonic()
        for topic, payload in batches:
            await client.publish(topic, payload, qos=0)
        raw_s = time.monotonic() - raw0
    publisher = MqttPublisher(parse_mqtt_url(url), topics, capacity=samples // batch + 100)
    sink = await MqttSink(publisher, batch_samples=batch).start()
    assert await publisher.wait_connected(10)
    wall0 = time.monotonic()
    for tick in range(per_board):
        for board in range(0x10, 0x10 + BOARDS):
            sink.sample(synthetic(board, tick))
    produce_s = time.monotonic() - wall0
    stats = await sink.close(flush_timeout_s=60.0)
    total_s = time.monotonic() - wall0
    drain_s = total_s - produce_s  # the producer loop never yields: the publisher sends after it
    sent = stats.published

    return {
        "capacity_samples_per_s": BOARDS * per_board / drain_s,
        "end_to_end_samples_per_s": BOARDS * per_board / total_s,
        "producer_samples_per_s": BOARDS * per_board / produce_s,
        "baseline_raw_samples_per_s": len(batches) * batch / raw_s,
        "capacity_messages": sent,
        "capacity_dropped_batches": stats.dropped_batches,
    }


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="5 s real time, fewer capacity samples")
    parser.add_argument("--seconds", type=float, help="real-time phase length (default 20 s, quick 5 s)")
    parser.add_argument("--batch", type=int, default=BATCH, help="samples per message (default %(default)s)")
    args = parser.parse_args()
    seconds = args.seconds or (QUICK_SECONDS if args.quick else SECONDS)
    n_capacity = QUICK_CAPACITY_SAMPLES if args.quick else CAPACITY_SAMPLES
    with tempfile.TemporaryDirectory() as tmp, mosquitto(Path(tmp)) as port:
        rt = await realtime(port, seconds, args.batch)
        cap = await capacity(port, n_capacity, args.batch)
    print(f"real time, {rt['boards']} boards at 100 Hz for {rt['seconds']:.1f} s, batches of {args.batch}:")
    print(
        f"  subscriber received {rt['received_samples']} of {rt['bench_samples']} samples "
        f"({rt['samples_per_s']:.0f} samples/s), lost {rt['lost_samples']}, "
        f"dropped batches {rt['dropped_batches']}, link losses {rt['link_lost_samples']}"
    )
    print(
        f"  device tick -> subscriber: p50 {rt['p50_latency_ms']:.1f} ms, p99 {rt['p99_latency_ms']:.1f} ms, "
        f"max {rt['max_latency_ms']:.1f} ms (a batch waits at most {BATCH_MAX_AGE_S * MS:.0f} ms)"
    )
    print(
        f"  baseline device tick -> bench client: p50 {rt['baseline_p50_latency_ms']:.2f} ms, "
        f"p99 {rt['baseline_p99_latency_ms']:.2f} ms; ratio p50 "
        f"{rt['p50_latency_ms'] / max(rt['baseline_p50_latency_ms'], 1e-3):.0f}x"
    )
    print(
        f"capacity: MqttSink publisher {cap['capacity_samples_per_s']:.0f} samples/s "
        f"(producer side {cap['producer_samples_per_s']:.0f}/s, never waits; both in one process "
        f"{cap['end_to_end_samples_per_s']:.0f}/s); raw aiomqtt loop "
        f"{cap['baseline_raw_samples_per_s']:.0f} samples/s; ratio "
        f"{cap['capacity_samples_per_s'] / cap['baseline_raw_samples_per_s']:.2f}; headroom over 8 x 100 Hz "
        f"{cap['capacity_samples_per_s'] / (BOARDS * 100):.0f}x"
    )
    result = {
        "boards": rt["boards"],
        "samples_per_s": round(rt["samples_per_s"], 1),
        "p50_latency_ms": round(rt["p50_latency_ms"], 2),
        "p99_latency_ms": round(rt["p99_latency_ms"], 2),
        "lost_samples": rt["lost_samples"],
        "max_latency_ms": round(rt["max_latency_ms"], 2),
        "baseline_p50_latency_ms": round(rt["baseline_p50_latency_ms"], 3),
        "baseline_p99_latency_ms": round(rt["baseline_p99_latency_ms"], 3),
        "dropped_batches": rt["dropped_batches"],
        "batch_samples": args.batch,
        "capacity_samples_per_s": round(cap["capacity_samples_per_s"]),
        "end_to_end_capacity_samples_per_s": round(cap["end_to_end_samples_per_s"]),
        "baseline_raw_samples_per_s": round(cap["baseline_raw_samples_per_s"]),
        "capacity_ratio_vs_raw": round(cap["capacity_samples_per_s"] / cap["baseline_raw_samples_per_s"], 3),
        "seconds": round(rt["seconds"], 2),
    }
    print(json.dumps(result))


if __name__ == "__main__":
    asyncio.run(main())
