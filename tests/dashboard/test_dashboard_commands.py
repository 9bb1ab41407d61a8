"""Commands from a tab, on a real emulated board: the MQTT commands' guards, ownership before any write,
the lease a tab renews (and that lapses into idle when it stops), stop that always works."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator, Iterator
from typing import Any

import pytest
from dashboard_helpers import client, emulator, hello, make_app, ws_url

from bench.client import BoardClient
from bench.dashboard.commands import DashboardCommands
from bench.dashboard.hub import DashboardHub
from protocol.constants import Mode

A, B = 0x10, 0x11


@pytest.fixture(scope="module")
def emulated() -> Iterator[dict[str, Any]]:
    with emulator(boards=2, speed="1") as info:
        yield info


@pytest.fixture
async def board_client(emulated: dict[str, Any]) -> AsyncIterator[BoardClient]:
    c = await BoardClient.connect(emulated["pty"])
    try:
        for board in (A, B):
            await c.write(board, {"MODE": 0})
            await c.write(board, {"CLEAR_FAULTS": 255})
            await c.write(board, {"POSITION_SETPOINT": 100.0})
        yield c
    finally:
        await c.close()


def service(c: BoardClient, **options: Any) -> tuple[DashboardCommands, dict[int, dict[str, Any]]]:
    facts: dict[int, dict[str, Any]] = {}
    commands = DashboardCommands(
        c, {A}, {A, B}, on_state=lambda b, f: facts.setdefault(b, {}).update(f), **options
    )
    return commands, facts


async def test_a_board_not_enabled_or_a_value_out_of_range_is_refused_and_never_written(board_client) -> None:
    commands, _ = service(board_client)
    reply = await commands.handle("t1", "0x11", "setpoint", {"position_mm": 120.0})
    assert reply["ok"] is False and reply["error"]["code"] == "COMMANDS_DISABLED"
    reply = await commands.handle("t1", "0x10", "setpoint", {"position_mm": 250.0})
    assert reply["error"]["code"] == "OUT_OF_RANGE" and reply["error"]["register"] == "POSITION_SETPOINT"
    reply = await commands.handle("t1", "0x10", "mode", {"mode": "warp"})
    assert reply["error"]["code"] == "BAD_VALUE"
    reply = await commands.handle("t1", "0x42", "stop", {})
    assert reply["error"]["code"] == "NO_SUCH_BOARD"
    for board in (A, B):
        assert (await board_client.read(board, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"] == 100.0
    assert board_client.held_boards == ()
    assert commands.stats.rejected == 4 and commands.stats.applied == 0


async def test_an_applied_command_holds_the_board_and_answers_what_it_reads_back(board_client) -> None:
    commands, facts = service(board_client)
    reply = await commands.handle("t1", "0x10", "setpoint", {"position_mm": 120.0})
    assert reply["ok"] is True and reply["readback"] == {"POSITION_SETPOINT": 120.0}
    reply = await commands.handle("t1", "0x10", "mode", {"mode": "position"})
    assert reply["readback"] == {"MODE": int(Mode.POSITION)}
    assert board_client.held_boards == (A,) and commands.holder(A) == "t1"
    assert facts[A]["holder"] == "t1" and facts[A]["lease"] == "held"
    # another tab cannot take it, and nothing is written for it
    reply = await commands.handle("t2", "0x10", "setpoint", {"position_mm": 60.0})
    assert reply["error"]["code"] == "BOARD_HELD" and "dashboard tab t1" in reply["error"]["message"]
    assert (await board_client.read(A, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"] == 120.0
    await commands.close()
    assert (await board_client.read(A, ["MODE"]))["MODE"] == int(Mode.IDLE)
    assert board_client.held_boards == ()


async def test_a_board_a_run_holds_is_left_alone_but_stop_always_works(board_client) -> None:
    commands, _ = service(board_client)
    await board_client.claim([A], "experiment position_step")
    try:
        await board_client.write(A, {"MODE": int(Mode.POSITION)})
        reply = await commands.handle("t1", "0x10", "setpoint", {"position_mm": 150.0})
        assert (
            reply["error"]["code"] == "BOARD_HELD" and "experiment position_step" in reply["error"]["message"]
        )
        assert (await board_client.read(A, ["POSITION_SETPOINT"]))["POSITION_SETPOINT"] == 100.0
        reply = await commands.handle("t1", "0x10", "stop", {"anything": "is ignored"})
        assert reply["ok"] is True and reply["readback"] == {"MODE": int(Mode.IDLE)}
    finally:
        await board_client.release([A], "experiment position_step")


async def test_the_lease_keeps_the_board_while_the_tab_renews_and_lapses_into_idle_when_it_stops(
    board_client,
) -> None:
    commands, facts = service(board_client, lease_ms=400)
    assert (await commands.handle("t1", "0x10", "mode", {"mode": "position"}))["ok"]
    for _ in range(6):  # 1.2 s, three leases long, renewed every 0.2 s
        await asyncio.sleep(0.2)
        assert await commands.renew("t1") == [A]
    assert board_client.held_boards == (A,)
    state = await board_client.read(A, ["MODE", "FAULTS"])
    assert state == {"MODE": int(Mode.POSITION), "FAULTS": 0}
    await asyncio.sleep(0.9)  # the tab closed: nobody renews
    assert board_client.held_boards == ()
    assert facts[A]["lease"] == "lapsed" and commands.holder(A) is None
    assert (await board_client.read(A, ["MODE"]))["MODE"] == int(Mode.IDLE)


async def test_stop_all_and_clear_faults(board_client) -> None:
    commands, _ = service(board_client)
    assert (await commands.handle("t1", "0x10", "clear_faults", {}))["readback"] == {"FAULTS": 0}
    assert (await commands.handle("t1", "0x10", "clear_faults", {"x": 1}))["error"]["code"] == "BAD_PAYLOAD"
    assert (await commands.handle("t1", "0x10", "mode", {"mode": "position"}))["ok"]
    reply = await commands.handle("t1", "*", "stop_all", {})
    assert reply["ok"] is True and list(reply["boards"]) == ["0x10"]
    assert (await board_client.read(A, ["MODE"]))["MODE"] == int(Mode.IDLE)
    assert board_client.held_boards == ()


def test_commands_are_refused_over_the_websocket_when_the_dashboard_has_none() -> None:
    hub = DashboardHub()
    with (
        client(make_app(hub)) as c,
        c.websocket_connect(ws_url(), headers={"origin": "http://127.0.0.1:8050"}) as ws,
    ):
        ws.send_text(hello())
        assert ws.receive_json()["commands"] == {"enabled": []}
        ws.send_text('{"type": "command", "id": 7, "board": "0x10", "command": "stop", "args": {}}')
        for _ in range(50):
            message = ws.receive_json()
            if message["type"] == "reply":
                break
        assert message["id"] == 7 and message["ok"] is False
        assert message["error"]["code"] == "COMMANDS_DISABLED"


def test_enabling_commands_for_a_board_not_streamed_is_refused() -> None:
    with pytest.raises(ValueError, match="does not stream"):
        DashboardCommands(object(), {0x12}, {A, B})  # type: ignore[arg-type]
