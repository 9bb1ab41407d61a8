"""The emulator as a subprocess (``python -m emulator --speed max ... --json``), driven over its pty and its
TCP port by a host written with plain pyserial and the protocol codec.

One emulator serves the whole module (lockstep: device time advances only on the credit the tests grant,
so nothing here depends on wall-clock timing); each test leaves the boards idle with faults cleared.
"""

from __future__ import annotations

import random
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from emu_host import EmulatorProcess, HostClient, register

from protocol.codec import encode
from protocol.constants import (
    BRIDGE_ADDRESS,
    FIXTURE_ADDRESS,
    HOST_HOLD_TIMEOUT_MS,
    DeviceKind,
    ErrorCode,
    FaultBit,
    Mode,
)
from protocol.messages import ErrorReply, IdentifyRequest, ReadRequest, WriteRequest
from protocol.registers import by_name
from protocol.version import PROTOCOL_VERSION

BOARD = 0x10
OTHER_BOARD = 0x11
ABSENT_BOARD = 0x30
ALL_FAULTS = int(
    FaultBit.WATCHDOG | FaultBit.SOFT_LIMIT | FaultBit.FORCE_LIMIT | FaultBit.SENSOR | FaultBit.OVERRUN
)
R_LINK_BER_PPM = by_name("LINK_BER_PPM", DeviceKind.FIXTURE).address
CHUNK_TICKS = 20
"""Credit granted per frame while a loop runs: a host frame every 20 ticks keeps the 500 ms watchdog fed."""


@pytest.fixture(scope="module")
def emulator(tmp_path_factory: pytest.TempPathFactory) -> Iterator[EmulatorProcess]:
    link = tmp_path_factory.mktemp("emulator") / "pneumo0"
    emu = EmulatorProcess("--speed", "max", "--boards", "2", "--tcp", "0", "--link", str(link), "--seed", "3")
    yield emu
    code, stderr = emu.terminate()
    assert code == 0, stderr
    assert not link.exists()


@pytest.fixture
def client(emulator: EmulatorProcess) -> Iterator[HostClient]:
    with HostClient(emulator.info["link"]) as host:
        yield host
        for board in (BOARD, OTHER_BOARD):
            host.write_ok(board, MODE=Mode.IDLE)
            host.write_ok(board, CLEAR_FAULTS=ALL_FAULTS)
        host.stream(0, [])


def run_ticks(host: HostClient, ticks: int, chunk: int = CHUNK_TICKS) -> int:
    """Grant ``ticks`` in chunks, each time waiting until they have run and feeding the board's watchdog
    before the next (a grant to the bridge feeds no board); returns the bridge TICK."""
    start = host.read1(BRIDGE_ADDRESS, "TICK")
    done = 0
    while done < ticks:
        step = min(chunk, ticks - done)
        host.keepalive([BOARD])
        host.grant(step)
        done += step
        host.wait_tick(BRIDGE_ADDRESS, start + done)
    return start + done


def wait_streamed_tick(host: HostClient, tick: int) -> None:
    """Pump telemetry (which feeds no watchdog) until the sample of ``tick`` has arrived."""
    deadline = time.monotonic() + 5.0
    while not (host.telemetry and host.telemetry[-1].tick >= tick):
        assert time.monotonic() < deadline, f"no telemetry for tick {tick}"
        host.pump()


def test_json_line_names_every_endpoint(emulator: EmulatorProcess) -> None:
    info = emulator.info
    assert info["pty"].startswith("/dev/pts/")
    assert Path(info["link"]).resolve() == Path(info["pty"]).resolve()
    assert info["tcp"].startswith("socket://127.0.0.1:")
    assert info["boards"] == [BOARD, OTHER_BOARD]
    assert info["speed"] == "max"
    assert info["pid"] == emulator.process.pid


def test_identify_every_device_and_no_such_board_for_an_absent_address(client: HostClient) -> None:
    assert client.identify(BRIDGE_ADDRESS).device_kind == DeviceKind.BRIDGE
    for board in (BOARD, OTHER_BOARD):
        reply = client.identify(board)
        assert reply.device_kind == DeviceKind.ACTUATOR
        assert reply.protocol_version == PROTOCOL_VERSION
    assert client.identify(FIXTURE_ADDRESS).device_kind == DeviceKind.FIXTURE
    reply = client.request(IdentifyRequest(address=ABSENT_BOARD, seq=client.next_seq()))
    assert isinstance(reply, ErrorReply) and reply.code == ErrorCode.NO_SUCH_BOARD


def test_registers_are_written_and_read_back(client: HostClient) -> None:
    before = client.read(BOARD, "PWM_LIMIT", "PWM_DEADZONE")
    client.write_ok(BOARD, PWM_LIMIT=200, PWM_DEADZONE=17)
    assert client.read(BOARD, "PWM_LIMIT", "PWM_DEADZONE") == {"PWM_LIMIT": 200, "PWM_DEADZONE": 17}
    assert client.read1(OTHER_BOARD, "PWM_LIMIT") == before["PWM_LIMIT"]  # boards are separate
    client.write_ok(BOARD, **before)


def test_an_out_of_range_write_is_refused_with_its_error_and_changes_nothing(client: HostClient) -> None:
    before = client.read(BOARD, "PWM_LIMIT", "PWM_DEADZONE")
    reply = client.write(BOARD, PWM_LIMIT=256)
    assert isinstance(reply, ErrorReply)
    assert reply.code == ErrorCode.OUT_OF_RANGE and reply.register == register("PWM_LIMIT", BOARD)
    # atomic: a valid first write is not applied when the second one is refused
    reply = client.write(BOARD, PWM_DEADZONE=20, PWM_LIMIT=-1)
    assert isinstance(reply, ErrorReply) and reply.code == ErrorCode.OUT_OF_RANGE
    assert client.read(BOARD, "PWM_LIMIT", "PWM_DEADZONE") == before


def test_position_step_in_pfc_o_reaches_the_setpoint(client: HostClient) -> None:
    # the board's own valve compensation, as it comes up commissioned for its plant (docs/calibration.md),
    # then a step 100 mm -> 150 mm
    assert client.read(BOARD, "PWM_DEADZONE")["PWM_DEADZONE"] > 0
    client.write_ok(BOARD, POSITION_SETPOINT=10_000, MODE=Mode.POSITION)
    run_ticks(client, 200)
    client.stream(1, [BOARD])
    tick = client.write_ok(BOARD, POSITION_SETPOINT=15_000).tick
    run_ticks(client, 400)  # 4 s of device time
    wait_streamed_tick(client, tick + 399)
    samples = [frame.samples[0] for frame in client.telemetry if tick <= frame.tick < tick + 400]
    assert len(samples) == 400
    positions_mm = [sample.position_counts * 0.01 for sample in samples]
    assert all(sample.mode == Mode.POSITION and sample.faults == 0 for sample in samples)
    assert next(i for i, y in enumerate(positions_mm) if y > 145.0) < 50  # 90 % of the step within 0.5 s
    assert max(abs(y - 150.0) for y in positions_mm[-100:]) < 1.0  # within 2 % over the last second
    client.write_ok(BOARD, MODE=Mode.IDLE)


def test_watchdog_trips_to_idle_and_recovers_after_clear(client: HostClient) -> None:
    client.write_ok(BOARD, WATCHDOG_MS=100)  # 10 ticks without a host frame
    try:
        client.stream(1, [BOARD])
        client.write_ok(BOARD, PWM_OPEN_LOOP=0, MODE=Mode.OPEN_LOOP)
        tick = client.read1(BRIDGE_ADDRESS, "TICK")
        client.grant(30)  # one frame, then 30 ticks of silence from the host
        wait_streamed_tick(client, tick + 29)
        state = client.read(BOARD, "MODE", "FAULTS")
        assert state["MODE"] == Mode.IDLE and state["FAULTS"] & FaultBit.WATCHDOG
        refused = client.write(BOARD, MODE=Mode.OPEN_LOOP)
        assert isinstance(refused, ErrorReply) and refused.code == ErrorCode.FAULT_ACTIVE
        client.write_ok(BOARD, CLEAR_FAULTS=int(FaultBit.WATCHDOG))
        client.write_ok(BOARD, MODE=Mode.OPEN_LOOP)
        run_ticks(client, 5, chunk=5)
        assert client.read(BOARD, "MODE", "FAULTS") == {"MODE": Mode.OPEN_LOOP, "FAULTS": 0}
    finally:
        client.write_ok(BOARD, MODE=Mode.IDLE)
        client.write_ok(BOARD, WATCHDOG_MS=by_name("WATCHDOG_MS").default)


def test_garbage_mid_stream_costs_at_most_the_frame_it_hits(client: HostClient) -> None:
    errors_before = sum(client.read(BRIDGE_ADDRESS, "CRC_ERRORS", "FRAMING_ERRORS").values())
    garbage = bytes(random.Random(11).randrange(1, 256) for _ in range(300))  # no delimiter inside
    corrupted_request = ReadRequest(address=BOARD, seq=client.next_seq(), registers=[0x10])
    corrupted = bytearray(encode(corrupted_request))
    corrupted[3] ^= 0x40
    swallowed = IdentifyRequest(address=BOARD, seq=client.next_seq())  # glued to the garbage: lost
    after_delimiter = IdentifyRequest(address=BOARD, seq=client.next_seq())
    after_corrupt = IdentifyRequest(address=OTHER_BOARD, seq=client.next_seq())
    client.port.write(
        garbage + encode(swallowed) + b"\x13\x11\r\n\x00" + encode(after_delimiter) + bytes(corrupted)
        + encode(after_corrupt)
    )  # fmt: skip
    assert client.await_reply(after_delimiter).seq == after_delimiter.seq
    assert client.await_reply(after_corrupt).address == OTHER_BOARD
    answered = {(event.address, event.seq) for event in client.pending}
    assert (BOARD, swallowed.seq) not in answered and (BOARD, corrupted_request.seq) not in answered
    errors_after = sum(client.read(BRIDGE_ADDRESS, "CRC_ERRORS", "FRAMING_ERRORS").values())
    assert errors_after >= errors_before + 3  # garbage+swallowed, the control bytes, the corrupted frame


def test_a_client_that_disconnects_and_reconnects_finds_the_same_boards(emulator: EmulatorProcess) -> None:
    with HostClient(emulator.info["link"]) as first:
        first.write_ok(BOARD, PWM_DEADZONE=23)
        tick = first.read1(BRIDGE_ADDRESS, "TICK")
    with HostClient(emulator.info["pty"]) as second:  # the pty itself, not the symlink
        assert second.read1(BOARD, "PWM_DEADZONE") == 23
        second.write_ok(BOARD, PWM_DEADZONE=by_name("PWM_DEADZONE").default)
        assert second.read1(BRIDGE_ADDRESS, "TICK") == tick  # lockstep: nothing ran in between


def test_tcp_clients_in_turn_share_the_boards_with_the_pty(emulator: EmulatorProcess) -> None:
    for value in (31, 32):
        time.sleep(HOST_HOLD_TIMEOUT_MS / 1000 + 0.1)  # the pty host (an earlier test) has gone quiet
        with HostClient(emulator.info["tcp"]) as tcp:
            assert tcp.identify(BOARD).device_kind == DeviceKind.ACTUATOR
            tcp.write_ok(BOARD, PWM_DEADZONE=value)
        # the TCP client disconnected: the pty may take the bridge at once
        with HostClient(emulator.info["link"]) as pty:
            assert pty.read1(BOARD, "PWM_DEADZONE") == value
    with HostClient(emulator.info["link"]) as pty:
        pty.write_ok(BOARD, PWM_DEADZONE=by_name("PWM_DEADZONE").default)


def test_a_setpoint_written_before_a_credit_lands_at_exactly_that_tick(client: HostClient) -> None:
    position = client.read1(BOARD, "POSITION")
    client.write_ok(BOARD, POSITION_SETPOINT=position, MODE=Mode.POSITION)
    client.stream(1, [BOARD])
    tick = run_ticks(client, 10, chunk=10)  # ticks 0..tick-1 have run
    client.write_ok(BOARD, POSITION_SETPOINT=position + 500)
    client.grant(1)
    wait_streamed_tick(client, tick)
    by_tick = {frame.tick: frame.samples[0] for frame in client.telemetry}
    assert by_tick[tick - 1].setpoint == position
    assert by_tick[tick].setpoint == position + 500


def test_link_latency_from_the_fixture_delays_replies_both_ways(client: HostClient) -> None:
    client.write_ok(FIXTURE_ADDRESS, LINK_LATENCY_US=40_000)
    try:
        started = time.monotonic()
        client.identify(BOARD)
        assert time.monotonic() - started >= 0.08 - 0.002  # 40 ms each way; a lower bound only
    finally:
        client.write_ok(FIXTURE_ADDRESS, LINK_LATENCY_US=0)


def test_bit_errors_from_the_fixture_are_counted_and_the_link_recovers(client: HostClient) -> None:
    crc_before = client.read1(BRIDGE_ADDRESS, "CRC_ERRORS")
    client.send(  # the reply may already be hit: do not wait for it
        WriteRequest(address=FIXTURE_ADDRESS, seq=client.next_seq(), writes=[(R_LINK_BER_PPM, 20_000)])
    )
    try:
        answered = sum(_answered(client, ReadRequest(BOARD, client.next_seq(), [0x10])) for _ in range(10))
        assert answered < 10  # 2 % of bits flipped: most 9-byte requests or their replies are hit
    finally:
        for _ in range(100):  # the reset must itself get through the faulty link
            reset = WriteRequest(address=FIXTURE_ADDRESS, seq=client.next_seq(), writes=[(R_LINK_BER_PPM, 0)])
            if _answered(client, reset):
                break
    assert client.read1(FIXTURE_ADDRESS, "LINK_BER_PPM") == 0
    assert client.read1(BRIDGE_ADDRESS, "CRC_ERRORS") > crc_before
    assert client.identify(BOARD).device_kind == DeviceKind.ACTUATOR


def _answered(client: HostClient, message: Any) -> bool:
    try:
        client.request(message, timeout_s=0.1)
    except TimeoutError:
        return False
    return True
