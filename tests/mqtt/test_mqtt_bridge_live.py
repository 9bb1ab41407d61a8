"""The bridge end to end: the built-in emulator (a real subprocess on a pty), the bench client, the SQLite
run log, a real mosquitto, and a plain aiomqtt subscriber.

- every telemetry sample of a run reaches the subscriber: the same samples, in the same order, as the log;
- the broker killed mid-run and restarted: the run completes, the log is complete, the bridge reconnects,
  restores its subscriptions and retained topics, resumes publishing, and reports what it dropped;
- commands: refused while disabled, an out-of-range setpoint answered with its error and not applied, a
  valid one applied at the board, stop.
"""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from bench.client import BoardClient
from bench.launcher import start_builtin_emulator
from bench.mqtt.bridge import BridgeOptions, BridgeReport, run_bridge
from bench.mqtt.commands import DEFAULT_LEASE_MS
from bench.mqtt.payloads import decode_telemetry
from bench.mqtt.settings import parse_mqtt_url
from bench.store import RunStore
from protocol.constants import Mode

RUN_TICKS_LOCKSTEP = 1500
RUN_TICKS_REALTIME = 400
COMPARED = ("tick", "position_mm", "force_n", "pwm", "setpoint", "mode", "status")


def mqtt_rows(payloads: list[bytes]) -> list[tuple]:
    return [tuple(getattr(r, f) for f in COMPARED) for p in payloads for r in decode_telemetry(p).samples]


def db_rows(db: Path, run_id: int, board: int) -> list[tuple]:
    store = RunStore.open(db)
    try:
        assert store.run(run_id).status == "completed"
        return [tuple(getattr(s, f) for f in COMPARED) for s in store.samples(run_id, board=board)]
    finally:
        store.close()


async def send_command(sub, bench_id: str, board: int, name: str, payload: dict) -> dict:
    """Publish a command as a commander does and return the bridge's reply to it."""
    before = len(sub.on(f"/reply/{name}"))
    topic = f"pneumo/v1/{bench_id}/0x{board:02x}/cmd/{name}"
    await sub.client.publish(topic, json.dumps(payload).encode(), qos=1)
    await sub.wait_for(lambda: len(sub.on(f"/reply/{name}")) > before, what=f"reply to {name}")
    return json.loads(sub.on(f"/reply/{name}")[-1])


async def test_subscriber_gets_every_sample_of_a_run_as_logged(
    mqtt_broker, collector, tmp_path: Path
) -> None:
    sub = await collector("pneumo/v1/every/#")
    db = tmp_path / "run.db"
    async with (
        start_builtin_emulator(plant="nonlinear", boards=2, seed=3, speed="max") as (url, handle),
        await BoardClient.connect(url) as client,
    ):
        boards = tuple(handle.boards)
        for board, mm in zip(boards, (60.0, 140.0), strict=True):  # a position step, so samples differ
            await client.write(board, {"POSITION_SETPOINT": mm, "MODE": int(Mode.POSITION)})
        start = await client.device_tick()
        report = await run_bridge(
            client,
            parse_mqtt_url(mqtt_broker.url),
            BridgeOptions(boards=boards, bench_id="every", db_path=db, until_tick=start + RUN_TICKS_LOCKSTEP),
        )
    await sub.wait_for(lambda: any(b'"experiment_finished"' in p for p in sub.on("/events")), what="finish")
    assert report.status == "completed" and report.mqtt is not None
    assert report.mqtt.dropped_batches == 0 and report.mqtt.unsent_at_close == 0
    for board in boards:
        logged = db_rows(db, report.run_id, board)
        assert len(logged) >= RUN_TICKS_LOCKSTEP
        assert [r[0] for r in logged] == list(range(logged[0][0], logged[0][0] + len(logged))), "no gaps"
        payloads = sub.on(f"/0x{board:02x}/telemetry")
        assert [decode_telemetry(p).batch_seq for p in payloads] == list(range(len(payloads)))
        assert mqtt_rows(payloads) == logged
        assert len({r[1] for r in logged}) > 10, "the rod moved"
    meta = json.loads(sub.on("/0x10/meta")[0])
    assert meta["identity"] and meta["registers"]["POSITION_SETPOINT"] == 60.0


async def test_broker_killed_mid_run_the_run_completes_and_publishing_resumes(
    restartable_broker, collector, tmp_path: Path
) -> None:
    broker = restartable_broker
    before = await collector("pneumo/v1/crash/#", port=broker.port)
    db = tmp_path / "run.db"
    ready = asyncio.Event()
    async with (
        start_builtin_emulator(plant="nonlinear", boards=1, seed=5, speed=1.0) as (url, _),
        await BoardClient.connect(url) as client,
    ):
        start = await client.device_tick()
        options = BridgeOptions(
            boards=(0x10,),
            bench_id="crash",
            db_path=db,
            until_tick=start + RUN_TICKS_REALTIME,
            enable_commands=frozenset({0x10}),
            queue_capacity=4,  # a short queue: a one-second outage overflows it
            reconnect_max_s=0.5,  # back within 0.5 s of the restart, well before the run ends
        )
        bridge = asyncio.create_task(
            run_bridge(client, parse_mqtt_url(broker.url), options, on_ready=lambda r: ready.set())
        )
        await before.wait_for(lambda: len(before.on("/telemetry")) >= 5, what="batches before the crash")
        seen_before = [decode_telemetry(p).batch_seq for p in before.on("/telemetry")]
        broker.kill()
        await asyncio.sleep(1.0)  # the bench keeps running and logging; the bridge retries
        assert not bridge.done()
        broker.start()
        after = await collector("pneumo/v1/crash/#", port=broker.port)
        # The bridge restores its retained topics on reconnect (this broker has no persistence) after
        # re-subscribing: once the metadata is back, commands are served again.
        await after.wait_for(lambda: after.on("/0x10/meta") != [], timeout_s=15, what="meta re-sent")
        await after.client.publish("pneumo/v1/crash/0x10/cmd/ks", b'{"ks_n_per_mm": 0.5, "id": 1}', qos=1)
        await after.wait_for(lambda: after.on("/reply/ks") != [], what="reply after reconnect")
        report: BridgeReport = await asyncio.wait_for(bridge, 30)
        assert (await client.read(0x10, ["KS"]))["KS"] == pytest.approx(0.5)
    assert report.status == "completed"
    logged = db_rows(db, report.run_id, 0x10)
    ticks = [r[0] for r in logged]
    assert ticks == list(range(ticks[0], ticks[0] + len(ticks))) and ticks[-1] >= start + RUN_TICKS_REALTIME
    assert json.loads(after.on("/reply/ks")[0])["ok"] is True
    resumed = [decode_telemetry(p) for p in after.on("/telemetry")]
    assert resumed and resumed[0].batch_seq > max(seen_before)
    assert resumed[-1].samples[-1].tick == ticks[-1], "publishing resumed up to the end of the run"
    after_rows = mqtt_rows(after.on("/telemetry"))
    assert after_rows == logged[len(logged) - len(after_rows) :], "what is published after is the log's tail"
    stats = report.mqtt
    assert stats is not None and stats.reconnects >= 1 and stats.connection_failures >= 1
    assert stats.dropped_batches > 0, "the outage overflowed the 4-message queue"
    published_batches = {b.batch_seq for b in resumed} | set(seen_before)
    total_batches = resumed[-1].batch_seq + 1
    assert len(published_batches) + stats.dropped_batches <= total_batches
    await after.wait_for(  # the final stats go out on close
        lambda: any(json.loads(p)["dropped_batches"] == stats.dropped_batches for p in after.on("/stats")),
        what="the drop count published",
    )


async def test_commands_guarded_validated_and_applied(mqtt_broker, collector) -> None:
    sub = await collector("pneumo/v1/cmds/+/reply/#", "pneumo/v1/cmds/+/state")
    stop = asyncio.Event()

    def command(board: int, name: str, payload: dict):
        return send_command(sub, "cmds", board, name, payload)

    async with (
        start_builtin_emulator(plant="nonlinear", boards=2, seed=1, speed=1.0) as (url, handle),
        await BoardClient.connect(url) as client,
    ):
        a, b = handle.boards
        options = BridgeOptions(boards=(a, b), bench_id="cmds", enable_commands=frozenset({a}))
        ready = asyncio.Event()
        bridge = asyncio.create_task(
            run_bridge(
                client,
                parse_mqtt_url(mqtt_broker.url),
                options,
                stop=stop,
                on_ready=lambda r: ready.set(),
            )
        )
        await asyncio.wait_for(ready.wait(), 20)
        await sub.wait_for(lambda: len(sub.on("/state")) >= 2, what="retained state of both boards")
        default_mm = (await client.read(b, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"]

        disabled = await command(b, "setpoint", {"position_mm": 50.0, "id": "d"})
        assert disabled["ok"] is False and disabled["error"]["code"] == "COMMANDS_DISABLED"
        disabled_stop = await command(b, "stop", {})
        assert disabled_stop["error"]["code"] == "COMMANDS_DISABLED"
        assert (await client.read(b, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"] == default_mm

        before_mm = (await client.read(a, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"]
        too_far = await command(a, "setpoint", {"position_mm": 250.0, "id": 2})
        assert too_far["ok"] is False and too_far["id"] == 2
        assert (
            too_far["error"]["code"] == "OUT_OF_RANGE" and too_far["error"]["register"] == "POSITION_SETPOINT"
        )
        assert (await client.read(a, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"] == before_mm

        ok = await command(a, "setpoint", {"position_mm": 120.0})
        assert ok["ok"] is True
        assert ok["applied"] == {"POSITION_SETPOINT": pytest.approx(120.0), "lease_ms": DEFAULT_LEASE_MS}
        moved = await command(a, "mode", {"mode": "position"})
        assert moved["ok"] is True
        values = await client.read(a, ["POSITION_SETPOINT", "MODE"])
        assert values == {"POSITION_SETPOINT": pytest.approx(120.0), "MODE": int(Mode.POSITION)}
        await sub.wait_for(
            lambda: any(json.loads(p).get("mode") == "position" for p in sub.on(f"0x{a:02x}/state")),
            what="state showing position mode",
        )
        halted = await command(a, "stop", {"id": "halt"})
        assert halted["ok"] is True and halted["id"] == "halt"
        assert (await client.read(a, ["MODE"]))["MODE"] == int(Mode.IDLE)
        stop.set()
        report = await asyncio.wait_for(bridge, 20)
    assert report.status == "completed"
    assert report.commands is not None and report.commands.applied == 3
    assert report.commands.by_code == {"COMMANDS_DISABLED": 2, "OUT_OF_RANGE": 1}


async def test_a_commanded_board_moves_while_its_lease_is_renewed_and_stops_when_it_lapses(
    mqtt_broker, collector
) -> None:
    sub = await collector("pneumo/v1/lease/+/reply/#", "pneumo/v1/lease/+/state")
    stop = asyncio.Event()

    def command(name: str, payload: dict):
        return send_command(sub, "lease", 0x10, name, payload)

    async with (
        start_builtin_emulator(plant="nonlinear", boards=1, seed=4, speed=1.0) as (url, _),
        await BoardClient.connect(url) as client,
    ):
        await client.write(0x10, {"WATCHDOG_MS": 200})
        options = BridgeOptions(boards=(0x10,), bench_id="lease", enable_commands=frozenset({0x10}))
        ready = asyncio.Event()
        bridge = asyncio.create_task(
            run_bridge(
                client, parse_mqtt_url(mqtt_broker.url), options, stop=stop, on_ready=lambda r: ready.set()
            )
        )
        await asyncio.wait_for(ready.wait(), 20)
        await sub.wait_for(lambda: sub.on("/state") != [], what="the board's state (commands subscribed)")
        assert (await command("setpoint", {"pwm": 30, "lease_ms": 500}))["ok"] is True
        assert (await command("mode", {"mode": "open_loop", "lease_ms": 500}))["ok"] is True
        for _ in range(8):  # 1.6 s of renewals every 0.2 s: three watchdog periods and three leases
            await asyncio.sleep(0.2)
            assert (await command("renew", {"lease_ms": 500}))["applied"] == {"lease_ms": 500}
        state = await client.read(0x10, ["MODE", "FAULTS"])
        assert state == {"MODE": int(Mode.OPEN_LOOP), "FAULTS": 0}, "held while the lease was renewed"
        # the commander goes quiet: the lease lapses after 0.5 s and the bridge puts the board idle
        t0 = asyncio.get_running_loop().time()
        while (await client.read(0x10, ["MODE"]))["MODE"] != int(Mode.IDLE):
            assert asyncio.get_running_loop().time() - t0 < 2.0, "the board kept running after its lease"
            await asyncio.sleep(0.02)
        stopped_after = asyncio.get_running_loop().time() - t0
        assert stopped_after >= 0.2  # not before the lease's end (less the renewal's own age)
        too_long = await command("renew", {"lease_ms": options.max_lease_ms + 1})
        assert too_long["ok"] is False and too_long["error"]["code"] == "BAD_VALUE"
        stop.set()
        await asyncio.wait_for(bridge, 20)


async def test_a_reply_says_what_the_board_drives_not_what_was_asked(mqtt_broker, collector) -> None:
    sub = await collector("pneumo/v1/limit/+/reply/#", "pneumo/v1/limit/+/state")
    stop = asyncio.Event()

    def command(board: int, name: str, payload: dict):
        return send_command(sub, "limit", board, name, payload)

    async with (
        start_builtin_emulator(plant="nonlinear", boards=1, seed=3, speed=1.0) as (url, handle),
        await BoardClient.connect(url) as client,
    ):
        (a,) = handle.boards
        await client.write(a, {"PWM_LIMIT": 100})
        options = BridgeOptions(boards=(a,), bench_id="limit", enable_commands=frozenset({a}))
        ready = asyncio.Event()
        bridge = asyncio.create_task(
            run_bridge(
                client, parse_mqtt_url(mqtt_broker.url), options, stop=stop, on_ready=lambda r: ready.set()
            )
        )
        await asyncio.wait_for(ready.wait(), 20)
        await sub.wait_for(lambda: len(sub.on("/state")) >= 1, what="the board's retained state")
        assert (await command(a, "mode", {"mode": "open_loop"}))["ok"] is True
        within = await command(a, "setpoint", {"pwm": -60})
        assert within["applied"] == {"PWM_OPEN_LOOP": -60, "lease_ms": DEFAULT_LEASE_MS}
        beyond = await command(a, "setpoint", {"pwm": 200})
        assert beyond["ok"] is True
        assert beyond["applied"] == {
            "PWM_OPEN_LOOP": 100,
            "requested": {"PWM_OPEN_LOOP": 200},
            "limited_by": {"PWM_OPEN_LOOP": "PWM_LIMIT"},
            "lease_ms": DEFAULT_LEASE_MS,
        }
        await asyncio.sleep(0.1)  # some ticks: the board has driven the setpoint
        assert (await client.read(a, ["PWM_APPLIED"]))["PWM_APPLIED"] == 100
        await command(a, "stop", {})
        stop.set()
        report = await asyncio.wait_for(bridge, 20)
    assert report.status == "completed"
