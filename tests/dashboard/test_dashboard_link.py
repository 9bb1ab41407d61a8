"""The dashboard's own boards through link loss: a built-in emulator that died is started again, the session
records one run per connection (the lost one failed, with the reason), and the hub keeps every board's
history on one timeline with the outage counted."""

from __future__ import annotations

import asyncio
import signal
from pathlib import Path

from bench.client import BoardClient
from bench.dashboard.embedded import EmbeddedSource
from bench.dashboard.hub import DashboardHub
from bench.dashboard.link import BuiltinConnector, retryable
from bench.errors import DeviceDisconnected, PortNotFound, UsageError
from bench.mqtt.backoff import Backoff
from bench.store import RunStore
from bench.workflows.session import EmulatorOptions


async def wait_for(condition, timeout_s: float = 30.0) -> None:  # type: ignore[no-untyped-def]
    async with asyncio.timeout(timeout_s):
        while not condition():
            await asyncio.sleep(0.05)


def held(hub: DashboardHub, key: str = "0x11") -> tuple[int, int, int]:
    """(samples, restarts, outage samples) of board ``key``."""
    with hub.locked() as boards:
        health = boards[key].health
        return health.samples, health.restarts, health.outage_lost


async def test_a_dead_built_in_emulator_is_started_again_and_the_history_kept(tmp_path: Path) -> None:
    connector = BuiltinConnector(EmulatorOptions(boards=2, speed=1.0))
    client = BoardClient()
    await connector.open(client)
    assert connector.handle is not None
    first_pid = connector.handle.pid
    hub = DashboardHub(tick_s=client.tick_s)
    source = EmbeddedSource(
        client, hub, (0x10, 0x11), connector=connector, db_path=tmp_path / "session.db",
        backoff=Backoff(0.1, 0.5),
    )  # fmt: skip
    stop = asyncio.Event()
    task = asyncio.create_task(source.run(stop))
    try:
        await wait_for(lambda: "0x11" in hub.board_keys() and held(hub)[0] > 100)
        connector.handle.process.send_signal(signal.SIGKILL)  # it dies without a word
        await wait_for(lambda: hub.link["state"] == "down")
        assert "disconnected" in hub.link["error"].lower() or "not found" in hub.link["error"].lower()
        await wait_for(lambda: hub.link["state"] == "up" and held(hub)[1] == 1)
        before = held(hub)[0]
        await wait_for(lambda: held(hub)[0] > before + 100)  # samples flow again
    finally:
        stop.set()
        await task
        await client.close()
        await connector.close()
    assert connector.starts == 2 and connector.handle.pid != first_pid
    _, restarts, outage = held(hub)
    assert restarts == 1 and outage > 0
    with hub.locked() as boards:
        buffer = boards["0x11"]
        ticks = buffer.live[:, 0]
        assert (ticks[1:] > ticks[:-1]).all()  # one timeline: the history before the restart kept, in order
        assert [g.kind for g in buffer.gaps] == ["outage"] and len(buffer.segments) == 2
    with RunStore.open(tmp_path / "session.db") as store:
        runs = store.runs()
        assert [r.status for r in runs] == ["failed", "completed"]  # the lost connection's run tells so
        errors = [e.error for e in store.events(runs[0].run_id) if e.event == "experiment_failed"]
        assert errors and "DeviceDisconnected" in errors[0]
        assert store.sample_count(runs[1].run_id) > 0
    assert source.reconnects == 1 and hub.link["outages"] == 1


def test_the_link_s_failures_are_ridden_out_and_a_mistake_is_not() -> None:
    assert retryable(DeviceDisconnected("/dev/ttyUSB0", "unplugged"))
    assert retryable(PortNotFound("/dev/ttyUSB0"))
    assert retryable(ConnectionResetError())
    assert not retryable(UsageError("bad register name"))
    assert not retryable(ValueError("a bug"))
