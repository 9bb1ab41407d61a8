"""The RFC 2217 endpoint against pyserial's own RFC 2217 client: the line's settings answered and reported
(baud in the BAUD register, DTR/RTS kept and harmless, a break ending a partial frame, 8N1 only), frames
with 0xFF bytes intact through Telnet's escaping, and a second client beside the one that holds the bridge:
its reads served, its commands refused OTHER_HOST, its Telnet state and baud rate its own."""

from __future__ import annotations

import time
from typing import Any

import pytest
import serial
from emu_host import HostClient

from emulator.app import EmulatorThread
from emulator.config import EmulatorConfig
from protocol.codec import encode
from protocol.constants import BRIDGE_ADDRESS, DeviceKind, ErrorCode, Mode
from protocol.messages import ErrorReply, ReadReply, ReadRequest
from protocol.registers import by_name

BOARD = 0x10
BAUD_REGISTER = by_name("BAUD", DeviceKind.BRIDGE).address
TICK_REGISTER = by_name("TICK", DeviceKind.BRIDGE).address
CONFIG = EmulatorConfig(plant="linear", seed=2, speed=None, pty=False, listen=("rfc2217://127.0.0.1:0",))


def _line(emu: EmulatorThread, client: int = 0) -> Any:
    return emu.call(lambda e: e.endpoints[0].clients[client].line)


def _boards(emu: EmulatorThread) -> dict[int, tuple[int, int]]:
    return emu.call(lambda e: {a: (b.mode, b.faults) for a, b in e.bridge.boards.items()})


def _wait_for(condition: Any, timeout_s: float = 5.0) -> None:
    end = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < end, "the emulator did not take the line setting"
        time.sleep(0.01)


def test_opening_asserts_dtr_and_rts_and_disturbs_no_board() -> None:
    with EmulatorThread(CONFIG) as emu:
        url = emu.info.endpoints["rfc2217"]
        assert url.startswith("rfc2217://127.0.0.1:") and emu.info.as_json()["rfc2217"] == url
        before = _boards(emu)
        with HostClient(url) as host:
            line = _line(emu)
            assert (line.dtr, line.rts, line.baudrate) == (True, True, 115200)
            assert emu.call(lambda e: e.bridge.frames_in) == 0  # Telnet and the lone 0x00 served nothing
            assert _boards(emu) == before
            host.write_ok(BOARD, WATCHDOG_MS=0)
            host.sync_write(2, [(BOARD, "POSITION_SETPOINT", 11_000), (BOARD, "MODE", Mode.POSITION)])
            host.grant(10)
            host.wait_tick(BOARD, 9)
            for level in (False, True, False):
                host.port.dtr = level
                host.port.rts = level
                _wait_for(lambda level=level: (line.dtr, line.rts) == (level, level))
            host.grant(5)
            host.wait_tick(BOARD, 14)
            assert host.read1(BOARD, "MODE") == Mode.POSITION and host.read1(BOARD, "FAULTS") == 0
            assert (host.port.cts, host.port.dsr, host.port.cd, host.port.ri) == (True, True, True, False)


def test_a_baud_change_is_answered_and_shown_in_the_baud_register() -> None:
    with EmulatorThread(CONFIG) as emu, HostClient(emu.info.endpoints["rfc2217"]) as host:
        for baud in (57_600, 9_600, 1_000_000):
            host.port.baudrate = baud  # pyserial waits for the server's answer and raises without it
            assert _line(emu).baudrate == baud
            assert host.read1(BRIDGE_ADDRESS, "BAUD") == baud
        with pytest.raises(ValueError, match="remote rejected value"):
            host.port.bytesize = serial.SEVENBITS
        with pytest.raises(ValueError, match="remote rejected value"):
            host.port.parity = serial.PARITY_EVEN


def test_a_break_ends_the_partial_frame_the_bridge_holds() -> None:
    with EmulatorThread(CONFIG) as emu, HostClient(emu.info.endpoints["rfc2217"]) as host:
        request = encode(ReadRequest(BRIDGE_ADDRESS, host.next_seq(), (BAUD_REGISTER,)))
        host.port.write(request[:4])  # half a frame: without a delimiter the next frame would be garbled
        host.port.send_break(0.01)
        _wait_for(lambda: _line(emu).breaks == 1)
        reply = host.request(ReadRequest(BRIDGE_ADDRESS, host.next_seq(), (BAUD_REGISTER,)))
        assert isinstance(reply, ReadReply) and reply.values[0].value == 115200


def test_frames_with_0xff_bytes_survive_the_telnet_escaping() -> None:
    ticks = 300
    with EmulatorThread(CONFIG) as emu, HostClient(emu.info.endpoints["rfc2217"]) as host:
        host.write_ok(BOARD, WATCHDOG_MS=0, PWM_OPEN_LOOP=-255, MODE=Mode.OPEN_LOOP)
        host.stream(1, [BOARD])
        for granted in range(30, ticks + 1, 30):  # as the bench grants: a backlog the host keeps up with
            host.grant(30)
            frames = host.wait_telemetry(granted, timeout_s=30.0)
        assert [frame.tick for frame in frames[:ticks]] == list(range(ticks))
        assert sum(encode(frame).count(0xFF) for frame in frames) > 0  # the escaping was exercised
        assert host.frame_errors == []
        assert host.read1(BRIDGE_ADDRESS, "CRC_ERRORS") == 0


def test_a_second_client_observes_the_holder_with_a_line_of_its_own() -> None:
    with EmulatorThread(CONFIG) as emu, HostClient(emu.info.endpoints["rfc2217"]) as first:
        first.write_ok(BOARD, WATCHDOG_MS=0)  # a command: the first client holds the bridge
        first.port.baudrate = 57_600
        with HostClient(emu.info.endpoints["rfc2217"]) as second:
            second.port.baudrate = 9_600  # answered on its own line; the bridge keeps the holder's rate
            assert (_line(emu, 0).baudrate, _line(emu, 1).baudrate) == (57_600, 9_600)
            assert _line(emu, 0) is not _line(emu, 1)
            assert second.read1(BRIDGE_ADDRESS, "BAUD") == 57_600  # reads are served
            reply = second.write(BOARD, PWM_OPEN_LOOP=10)
            assert isinstance(reply, ErrorReply) and reply.code == ErrorCode.OTHER_HOST
            second.port.send_break(0.01)  # a break on the observer's line is its own too
            _wait_for(lambda: _line(emu, 1).breaks == 1)
            assert _line(emu, 0).breaks == 0
        assert emu.call(lambda e: e.arbiter.holder is e.endpoints[0].clients[0])
        assert first.read1(BOARD, "PWM_OPEN_LOOP") == 0  # nothing of the refused write was applied
        assert first.identify(BRIDGE_ADDRESS).address == BRIDGE_ADDRESS
