"""``dashboard --mqtt``: the MQTT view of one bench (a real mosquitto between them) feeds the dashboard's
hub, every sample and event arriving under ``<bench>/<board>``."""

from __future__ import annotations

import asyncio
import contextlib
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from dashboard_helpers import sample

from bench.dashboard.hub import DashboardHub
from bench.dashboard.mqtt_source import MqttSource
from bench.mqtt import attach_mqtt
from bench.mqtt.settings import parse_mqtt_url
from bench.records import run_event

MOSQUITTO = ("/usr/sbin/mosquitto", "/usr/local/sbin/mosquitto")


@pytest.fixture
def broker(tmp_path: Path) -> Iterator[str]:
    binary = shutil.which("mosquitto") or next((p for p in MOSQUITTO if Path(p).exists()), None)
    if binary is None:
        pytest.fail("mosquitto is required for this test: apt-get install mosquitto (.ci/run does)")
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    config = tmp_path / "mosquitto.conf"
    config.write_text(f"listener {port} 127.0.0.1\nallow_anonymous true\npersistence false\n")
    process = subprocess.Popen(
        [binary, "-c", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    deadline = time.monotonic() + 10
    while True:
        with contextlib.suppress(OSError), socket.create_connection(("127.0.0.1", port), timeout=0.2):
            break
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail("mosquitto did not start")
        time.sleep(0.02)
    try:
        yield f"mqtt://127.0.0.1:{port}"
    finally:
        process.terminate()
        process.wait(timeout=5)


async def test_every_bench_on_the_broker_shows_up_in_the_hub(broker: str) -> None:
    hub = DashboardHub()
    source = MqttSource(parse_mqtt_url(broker), hub)
    stop = asyncio.Event()
    task = asyncio.create_task(source.run(stop))
    try:
        for _ in range(200):
            if hub.status.get("connected"):
                break
            await asyncio.sleep(0.02)
        assert hub.status["connected"] is True
        sink = await attach_mqtt(broker, bench_id="lab-d")
        try:
            sink.event(run_event("experiment_started", experiment="pstep", boards=(0x10,)))
            for tick in range(300):
                sink.sample(sample(tick))
                sink.sample(sample(tick, 0x11))
                if tick % 50 == 0:
                    await asyncio.sleep(0.01)
        finally:
            await sink.close()
        for _ in range(300):
            with hub.locked() as boards:
                done = all(
                    k in boards and boards[k].health.samples == 300 for k in ("lab-d/0x10", "lab-d/0x11")
                )
            if done:
                break
            await asyncio.sleep(0.02)
        with hub.locked() as boards:
            assert sorted(boards) == ["lab-d/0x10", "lab-d/0x11"]
            assert [int(t) for t in boards["lab-d/0x10"].live[:, 0]] == list(range(300))
            assert boards["lab-d/0x10"].gap_count == 0
        events, _ = hub.events_from(0)
        assert [(e["event"], e["bench"]) for e in events] == [("experiment_started", "lab-d")]
    finally:
        stop.set()
        await asyncio.wait_for(task, 10)
