"""The bridge, sans-I/O: dispatch, NO_SUCH_BOARD, SyncWrite at a tick, retry dedup, telemetry, resync after
garbage, the fixture, the watchdog fed by host frames, lockstep credit, and build_bridge's checks."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.assembly import build_bridge
from emulator.bus.bridge import Bridge
from protocol.codec import Decoder, encode, encode_frame
from protocol.constants import (
    BRIDGE_ADDRESS,
    FIXTURE_ADDRESS,
    GENERAL_CALL_ADDRESS,
    SYNC_QUEUE_DEPTH,
    DeviceKind,
    ErrorCode,
    FaultBit,
    MessageType,
    Mode,
    TimeMode,
)
from protocol.messages import (
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    KeepAlive,
    Message,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncWrite,
    Telemetry,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name
from protocol.values import to_raw


def a(name: str, kind: DeviceKind = DeviceKind.ACTUATOR) -> int:
    return by_name(name, kind).address


def exchange(bridge: Bridge, *requests: Message) -> list[Message]:
    """Send requests, return every decoded frame the bridge produced."""
    bridge.receive_bytes(b"".join(encode(r) for r in requests))
    return drain(bridge)


def drain(bridge: Bridge) -> list[Message]:
    decoder = Decoder()
    out: list[Message] = []
    for frame in bridge.take_outgoing():
        events = decoder.feed(frame)
        assert len(events) == 1 and not hasattr(events[0], "kind"), events
        out.append(events[0])  # type: ignore[arg-type]
    return out


@pytest.fixture
def bridge() -> Bridge:
    return build_bridge(3, [0x10, 0x11, 0x20], "linear", seed=0)


def test_dispatch_to_bridge_boards_and_fixture(bridge: Bridge) -> None:
    replies = exchange(
        bridge,
        IdentifyRequest(BRIDGE_ADDRESS, 1),
        IdentifyRequest(0x11, 2),
        IdentifyRequest(FIXTURE_ADDRESS, 3),
        ReadRequest(0x20, 4, [a("MODE"), a("POSITION")]),
        ReadRequest(BRIDGE_ADDRESS, 5, [a("FRAMES_IN", DeviceKind.BRIDGE), a("TICK", DeviceKind.BRIDGE)]),
    )
    assert [type(r) for r in replies] == [IdentifyReply, IdentifyReply, IdentifyReply, ReadReply, ReadReply]
    assert [(r.address, r.seq) for r in replies] == [
        (1, 1),
        (0x11, 2),
        (FIXTURE_ADDRESS, 3),
        (0x20, 4),
        (1, 5),
    ]
    assert [r.device_kind for r in replies[:3]] == [
        DeviceKind.BRIDGE,
        DeviceKind.ACTUATOR,
        DeviceKind.FIXTURE,
    ]
    assert replies[3].as_dict() == {a("MODE"): 0, a("POSITION"): 10_000}  # linear plant at rest at 100 mm
    assert replies[4].as_dict()[a("FRAMES_IN", DeviceKind.BRIDGE)] == 5


def test_absent_board_is_nacked_without_a_tick(bridge: Bridge) -> None:
    (reply,) = exchange(bridge, ReadRequest(0x30, 9, [a("MODE")]))
    assert isinstance(reply, ErrorReply)
    assert (reply.address, reply.seq, reply.code, reply.board) == (0x30, 9, ErrorCode.NO_SUCH_BOARD, 0x30)
    assert bridge.tick_count == 0
    absent_fixture = build_bridge(1, None, "linear", 0, fixture=False)
    (reply,) = exchange(absent_fixture, IdentifyRequest(FIXTURE_ADDRESS, 1))
    assert isinstance(reply, ErrorReply) and reply.code is ErrorCode.NO_SUCH_BOARD


def _sample_setpoints(frames: list[Message], board: int) -> dict[int, int]:
    return {
        f.tick: s.setpoint for f in frames if isinstance(f, Telemetry) for s in f.samples if s.board == board
    }


def test_sync_write_lands_at_exactly_the_scheduled_tick(bridge: Bridge) -> None:
    exchange(bridge, StreamConfig(BRIDGE_ADDRESS, 1, 1, [0x10, 0x11]))
    exchange(
        bridge,
        WriteRequest(0x10, 2, [(a("POSITION_SETPOINT"), 10_000), (a("MODE"), Mode.POSITION)]),
        WriteRequest(0x11, 3, [(a("POSITION_SETPOINT"), 10_000), (a("MODE"), Mode.POSITION)]),
    )
    frames: list[Message] = []
    for _ in range(5):
        bridge.receive_bytes(encode(IdentifyRequest(BRIDGE_ADDRESS, 4)))  # keeps the watchdog fed
        bridge.tick()
    frames += drain(bridge)
    sync = SyncWrite(
        GENERAL_CALL_ADDRESS,
        5,
        12,
        [(0x10, a("POSITION_SETPOINT"), 10_500), (0x11, a("POSITION_SETPOINT"), 9_800)],
    )
    (ack,) = exchange(bridge, sync)
    assert isinstance(ack, WriteReply) and ack.address == GENERAL_CALL_ADDRESS and ack.tick == 5
    assert bridge.pending_syncs == 1
    for k in range(5, 20):
        bridge.receive_bytes(encode(IdentifyRequest(BRIDGE_ADDRESS, k % 2)))
        bridge.tick()
    frames += drain(bridge)
    sp10, sp11 = _sample_setpoints(frames, 0x10), _sample_setpoints(frames, 0x11)
    assert all(sp10[t] == 10_000 and sp11[t] == 10_000 for t in range(12))
    assert all(sp10[t] == 10_500 and sp11[t] == 9_800 for t in range(12, 20))
    assert bridge.pending_syncs == 0


def test_sync_write_refusals(bridge: Bridge) -> None:
    for _ in range(3):
        bridge.tick()
    setpoint = a("POSITION_SETPOINT")
    (late,) = exchange(bridge, SyncWrite(GENERAL_CALL_ADDRESS, 1, 2, [(0x10, setpoint, 1)]))
    assert isinstance(late, ErrorReply) and late.code is ErrorCode.TOO_LATE
    (absent,) = exchange(
        bridge, SyncWrite(GENERAL_CALL_ADDRESS, 2, 9, [(0x10, setpoint, 1), (0x55, setpoint, 1)])
    )
    assert isinstance(absent, ErrorReply) and (absent.code, absent.board) == (ErrorCode.NO_SUCH_BOARD, 0x55)
    (bad,) = exchange(
        bridge, SyncWrite(GENERAL_CALL_ADDRESS, 3, 9, [(0x10, setpoint, 1), (0x11, setpoint, -5)])
    )
    assert isinstance(bad, ErrorReply) and (bad.code, bad.board, bad.register) == (
        ErrorCode.OUT_OF_RANGE,
        0x11,
        setpoint,
    )
    assert bridge.pending_syncs == 0  # refused frames queue nothing, not even their good entries
    for i in range(SYNC_QUEUE_DEPTH):
        (ok,) = exchange(bridge, SyncWrite(GENERAL_CALL_ADDRESS, 10 + i, 50 + i, [(0x10, setpoint, 100 + i)]))
        assert isinstance(ok, WriteReply)
    (full,) = exchange(bridge, SyncWrite(GENERAL_CALL_ADDRESS, 20, 60, [(0x10, setpoint, 1)]))
    assert isinstance(full, ErrorReply) and full.code is ErrorCode.QUEUE_FULL


def test_at_tick_zero_applies_at_the_next_tick(bridge: Bridge) -> None:
    bridge.tick()
    exchange(bridge, SyncWrite(GENERAL_CALL_ADDRESS, 1, 0, [(0x10, a("PWM_LIMIT"), 77)]))
    assert bridge.boards[0x10].read_raw(a("PWM_LIMIT")) == 255  # not before the tick
    bridge.tick()
    assert bridge.boards[0x10].read_raw(a("PWM_LIMIT")) == 77


def test_retry_is_answered_from_the_cache_and_not_applied_twice(bridge: Bridge) -> None:
    bridge.set_time_mode(TimeMode.LOCKSTEP)
    credit = a("CREDIT_TICKS", DeviceKind.BRIDGE)
    grant = WriteRequest(BRIDGE_ADDRESS, 42, [(credit, 5)])
    bridge.receive_bytes(encode(grant))
    first = bridge.take_outgoing()
    bridge.receive_bytes(encode(grant))  # the host lost the reply and retries
    assert bridge.take_outgoing() == first
    assert bridge.credit == 5
    exchange(bridge, WriteRequest(BRIDGE_ADDRESS, 43, [(credit, 5)]))  # a new request
    assert bridge.credit == 10
    ran = 0
    while bridge.take_credit():
        bridge.tick()
        ran += 1
    assert ran == 10 and bridge.tick_count == 10
    # the same seq with different bytes is a new request
    exchange(bridge, WriteRequest(BRIDGE_ADDRESS, 43, [(credit, 2)]))
    assert bridge.credit == 2


def test_a_new_session_identifying_the_bridge_clears_the_broadcast_retry_cache(bridge: Bridge) -> None:
    limit = a("PWM_LIMIT")
    sync = SyncWrite(GENERAL_CALL_ADDRESS, 7, 0, [(0x10, limit, 90)])
    exchange(bridge, sync)
    bridge.tick()
    exchange(bridge, WriteRequest(0x10, 1, [(limit, 255)]))
    exchange(bridge, sync)  # same seq, same bytes, same session: a retry, not applied again
    bridge.tick()
    assert bridge.boards[0x10].read_raw(limit) == 255
    exchange(bridge, IdentifyRequest(BRIDGE_ADDRESS, 1))  # a new host session starts
    exchange(bridge, sync)  # its first SyncWrite happens to repeat the old one: it must be applied
    bridge.tick()
    assert bridge.boards[0x10].read_raw(limit) == 90


def test_telemetry_period_and_board_selection() -> None:
    bridge = build_bridge(6, None, "linear", seed=0)
    (ack,) = exchange(bridge, StreamConfig(BRIDGE_ADDRESS, 1, 4, [0x12, 0x10]))
    assert isinstance(ack, WriteReply)
    for _ in range(12):
        bridge.tick()
    frames = drain(bridge)
    assert all(isinstance(f, Telemetry) for f in frames)
    assert [f.tick for f in frames] == [0, 4, 8]
    assert [f.seq for f in frames] == [0, 1, 2]
    # in address order, whichever order the host listed them in (a host reads a frame's ticks from it)
    assert all([s.board for s in f.samples] == [0x10, 0x12] for f in frames)
    # every board: 6 samples -> two frames per tick sharing the tick
    exchange(bridge, StreamConfig(BRIDGE_ADDRESS, 2, 5, []))
    for _ in range(12, 16):
        bridge.tick()
    frames = drain(bridge)
    assert [(f.tick, len(f.samples)) for f in frames] == [(15, 4), (15, 2)]
    assert [s.board for f in frames for s in f.samples] == list(range(0x10, 0x16))
    assert [f.seq for f in frames] == [3, 4]
    # TELEMETRY_PERIOD register and off
    exchange(bridge, WriteRequest(BRIDGE_ADDRESS, 3, [(a("TELEMETRY_PERIOD", DeviceKind.BRIDGE), 0)]))
    for _ in range(10):
        bridge.tick()
    assert drain(bridge) == []
    (bad,) = exchange(bridge, StreamConfig(BRIDGE_ADDRESS, 4, 1, [0x10, 0x40]))
    assert isinstance(bad, ErrorReply) and (bad.code, bad.board) == (ErrorCode.NO_SUCH_BOARD, 0x40)
    (dup,) = exchange(bridge, StreamConfig(BRIDGE_ADDRESS, 5, 1, [0x10, 0x10]))
    assert isinstance(dup, ErrorReply) and dup.code is ErrorCode.BAD_VALUE


@settings(max_examples=50, deadline=None)
@given(garbage=st.lists(st.binary(min_size=0, max_size=80), min_size=3, max_size=3), cut=st.integers(1, 40))
def test_garbage_between_frames_never_loses_sync(garbage: list[bytes], cut: int) -> None:
    """Each request is preceded by a delimiter (as hosts send after line noise); whatever garbage comes in
    between, in whatever chunks, every request is answered, in order."""
    bridge = build_bridge(1, None, "linear", seed=0)
    requests = [ReadRequest(0x10, seq, [a("MODE")]) for seq in range(3)]
    stream = b"".join(g + b"\x00" + encode(r) for g, r in zip(garbage, requests, strict=True))
    for start in range(0, len(stream), cut):
        bridge.receive_bytes(stream[start : start + cut])
    replies = [m for m in drain(bridge) if isinstance(m, ReadReply)]
    assert [r.seq for r in replies] == [0, 1, 2]


def test_corrupted_and_malformed_frames_are_counted_and_answered_when_intact(bridge: Bridge) -> None:
    good = encode(ReadRequest(0x10, 1, [a("MODE")]))
    corrupted = bytes([good[0], good[1] ^ 0x40, *good[2:]])
    malformed = encode_frame(0x10, MessageType.READ_REQUEST, 2, b"")  # no registers: bad payload length
    bridge.receive_bytes(corrupted + b"\xff\xfe\x00" + malformed + good)
    replies = drain(bridge)
    assert (
        isinstance(replies[0], ErrorReply) and replies[0].code is ErrorCode.BAD_LENGTH and replies[0].seq == 2
    )
    assert isinstance(replies[1], ReadReply) and replies[1].seq == 1
    assert bridge.read_register("CRC_ERRORS") == 1
    assert bridge.read_register("FRAMING_ERRORS") == 2  # the COBS garbage and the malformed frame
    assert bridge.read_register("FRAMES_IN") == 1


def test_each_board_is_fed_only_by_frames_for_it(bridge: Bridge) -> None:
    watch = [(a("WATCHDOG_MS"), 100), (a("MODE"), Mode.OPEN_LOOP)]  # 10 ticks
    exchange(bridge, WriteRequest(0x10, 1, watch), WriteRequest(0x11, 2, watch), WriteRequest(0x20, 3, watch))
    feeders = [
        lambda k: IdentifyRequest(0x10, k),  # a request at the board's address
        lambda k: SyncWrite(GENERAL_CALL_ADDRESS, k, 0, [(0x11, a("PWM_OPEN_LOOP"), 0)]),  # an entry for it
    ]
    for k in range(50):  # every 5 ticks: 0x10 by its own requests, 0x11 by sync-write entries
        if k % 5 == 0:
            bridge.receive_bytes(b"".join(encode(f(k % 256)) for f in feeders))
            bridge.receive_bytes(encode(IdentifyRequest(BRIDGE_ADDRESS, k % 256)))  # feeds no board
            bridge.receive_bytes(encode(IdentifyRequest(FIXTURE_ADDRESS, k % 256)))  # nor does this
            drain(bridge)
        bridge.tick()
    assert bridge.boards[0x10].mode == Mode.OPEN_LOOP and bridge.boards[0x11].mode == Mode.OPEN_LOOP
    assert bridge.boards[0x20].mode == Mode.IDLE and bridge.boards[0x20].faults & FaultBit.WATCHDOG
    assert not bridge.boards[0x10].faults and not bridge.boards[0x11].faults
    bridge.receive_bytes(b"\x01\x02\x03\x00")  # garbage is not a valid frame: it feeds nothing
    for _ in range(11):
        bridge.tick()
    assert all(bridge.boards[x].faults & FaultBit.WATCHDOG for x in (0x10, 0x11))
    assert all(bridge.boards[x].mode == Mode.IDLE for x in (0x10, 0x11))


def test_a_keepalive_feeds_only_the_boards_it_lists(bridge: Bridge) -> None:
    watch = [(a("WATCHDOG_MS"), 100), (a("MODE"), Mode.OPEN_LOOP)]
    exchange(bridge, WriteRequest(0x10, 1, watch), WriteRequest(0x11, 2, watch))
    for k in range(30):
        if k % 5 == 0:
            exchange(bridge, KeepAlive(BRIDGE_ADDRESS, k, (0x11,)))
            exchange(bridge, KeepAlive(BRIDGE_ADDRESS, 100 + k, (0x10, 0x30)))  # refused: feeds none
        bridge.tick()
    assert bridge.boards[0x11].mode == Mode.OPEN_LOOP
    assert bridge.boards[0x10].mode == Mode.IDLE and bridge.boards[0x10].faults & FaultBit.WATCHDOG


def test_keepalive_is_answered_and_refuses_absent_or_repeated_boards(bridge: Bridge) -> None:
    exchange(bridge, WriteRequest(0x10, 1, [(a("WATCHDOG_MS"), 100), (a("MODE"), Mode.OPEN_LOOP)]))
    for k in range(40):  # a KeepAlive every 5 ticks keeps the 10-tick watchdog fed
        if k % 5 == 0:
            (reply,) = exchange(bridge, KeepAlive(BRIDGE_ADDRESS, k, (0x10,)))
            assert isinstance(reply, WriteReply) and reply.tick == bridge.tick_count
        bridge.tick()
    assert bridge.boards[0x10].mode == Mode.OPEN_LOOP and not bridge.boards[0x10].faults
    (absent,) = exchange(bridge, KeepAlive(BRIDGE_ADDRESS, 100, (0x10, 0x30)))
    assert isinstance(absent, ErrorReply) and absent.code is ErrorCode.NO_SUCH_BOARD and absent.board == 0x30
    (repeated,) = exchange(bridge, KeepAlive(BRIDGE_ADDRESS, 101, (0x11, 0x11)))
    assert isinstance(repeated, ErrorReply) and repeated.code is ErrorCode.BAD_VALUE
    assert repeated.board == 0x11
    (ping,) = exchange(bridge, KeepAlive(BRIDGE_ADDRESS, 102, ()))
    assert isinstance(ping, WriteReply)


def test_fixture_acts_on_the_target_board_plant() -> None:
    bridge = build_bridge(2, [0x10, 0x11], "nonlinear", seed=0)
    fx = DeviceKind.FIXTURE
    (ok,) = exchange(
        bridge,
        WriteRequest(
            FIXTURE_ADDRESS,
            1,
            [
                (a("TARGET_BOARD", fx), 0x11),
                (a("PAYLOAD_G", fx), 3000),
                (a("CLAMP", fx), 1),
                (a("SUPPLY_KPA", fx), 600),
            ],
        ),
    )
    assert isinstance(ok, WriteReply)
    assert bridge.fixture is not None
    assert bridge.fixture.settings(0x11) == (3.0, True, 600_000.0)
    assert bridge.fixture.settings(0x10) == (0.0, False, 700_000.0)
    (back,) = exchange(bridge, WriteRequest(FIXTURE_ADDRESS, 2, [(a("TARGET_BOARD", fx), 0x10)]))
    assert isinstance(back, WriteReply)
    (shown,) = exchange(bridge, ReadRequest(FIXTURE_ADDRESS, 3, [a("PAYLOAD_G", fx), a("CLAMP", fx)]))
    assert shown.as_dict() == {a("PAYLOAD_G", fx): 0, a("CLAMP", fx): 0}
    # the clamp really holds board 0x11's rod: full PWM does not move it
    exchange(bridge, WriteRequest(0x11, 4, [(a("PWM_OPEN_LOOP"), 255), (a("MODE"), Mode.OPEN_LOOP)]))
    start = bridge.plants[0x11].position_mm
    for _ in range(20):
        bridge.tick()
    assert bridge.plants[0x11].position_mm == start
    (absent,) = exchange(bridge, WriteRequest(FIXTURE_ADDRESS, 5, [(a("TARGET_BOARD", fx), 0x12)]))
    assert isinstance(absent, ErrorReply) and (absent.code, absent.board) == (ErrorCode.NO_SUCH_BOARD, 0x12)
    (low,) = exchange(bridge, WriteRequest(FIXTURE_ADDRESS, 6, [(a("SUPPLY_KPA", fx), 100)]))
    assert isinstance(low, ErrorReply) and low.code is ErrorCode.BAD_VALUE
    exchange(
        bridge,
        WriteRequest(
            FIXTURE_ADDRESS,
            7,
            [(a("LINK_DROP_PPM", fx), 10), (a("LINK_BER_PPM", fx), 20), (a("LINK_LATENCY_US", fx), 30)],
        ),
    )
    assert bridge.link_faults == (10, 20, 30)


def test_time_mode_registers_and_lateness(bridge: Bridge) -> None:
    br = DeviceKind.BRIDGE
    exchange(bridge, WriteRequest(BRIDGE_ADDRESS, 1, [(a("TIME_MODE", br), 1), (a("SPEED_X100", br), 2500)]))
    assert bridge.time_mode == TimeMode.ACCELERATED and bridge.speed_factor == pytest.approx(25.0)
    bridge.set_tick_lateness(30_000, 30_000)  # accelerated: lateness is wall time, no overrun
    assert bridge.boards[0x10].faults == 0
    bridge.set_time_mode(TimeMode.REALTIME)
    bridge.set_tick_lateness(30_000, 30_000)
    assert bridge.boards[0x10].faults == FaultBit.OVERRUN
    (read,) = exchange(bridge, ReadRequest(0x10, 2, [a("MAX_TICK_LATENESS_US")]))
    assert read.as_dict() == {a("MAX_TICK_LATENESS_US"): 30_000}
    with pytest.raises(ValueError, match="speed factor"):
        bridge.set_time_mode(TimeMode.ACCELERATED, 1000.0)


def test_safe_shutdown_closes_every_valve(bridge: Bridge) -> None:
    for address in (0x10, 0x11, 0x20):
        exchange(bridge, WriteRequest(address, 1, [(a("PWM_OPEN_LOOP"), 50), (a("MODE"), Mode.OPEN_LOOP)]))
    bridge.tick()
    assert all(b.pwm_applied == 50 for b in bridge.boards.values())
    bridge.safe_shutdown()
    bridge.tick()
    assert all(b.mode == Mode.IDLE and b.pwm_applied == 0 and b.faults == 0 for b in bridge.boards.values())


def test_build_bridge_refuses_bad_buses() -> None:
    with pytest.raises(ValueError, match="n_boards"):
        build_bridge(0, None, "linear", 0)
    with pytest.raises(ValueError, match="n_boards"):
        build_bridge(17, None, "linear", 0)
    with pytest.raises(ValueError, match="2 boards but 1 addresses"):
        build_bridge(2, [0x10], "linear", 0)
    with pytest.raises(ValueError, match="repeat"):
        build_bridge(2, [0x10, 0x10], "linear", 0)
    with pytest.raises(ValueError, match="0x7e outside"):
        build_bridge(1, [0x7E], "linear", 0)
    bridge = build_bridge(2, [0x21, 0x08], "linear", 7, board_registers={"PWM_DEADZONE": 41})
    assert bridge.board_addresses() == (0x08, 0x21)
    assert all(b.read_raw(a("PWM_DEADZONE")) == 41 for b in bridge.boards.values())


def test_same_seed_same_telemetry() -> None:
    def run(seed: int) -> list[bytes]:
        bridge = build_bridge(2, None, "nonlinear", seed)
        bridge.receive_bytes(encode(StreamConfig(BRIDGE_ADDRESS, 1, 1, [])))
        bridge.receive_bytes(
            encode(
                WriteRequest(
                    0x10, 2, [(a("POSITION_SETPOINT"), to_raw("POSITION_SETPOINT", 120.0)), (a("MODE"), 2)]
                )
            )
        )
        out = []
        for _ in range(100):
            bridge.receive_bytes(encode(IdentifyRequest(BRIDGE_ADDRESS, 3)))
            bridge.tick()
            out += bridge.take_outgoing()
        return out

    assert run(3) == run(3)
