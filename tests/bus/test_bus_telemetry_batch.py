"""Telemetry batching (TELEMETRY_BATCH): whole ticks of 1-2 boards share a frame, a tick with a board missing
goes alone, and what is held goes out on a stream change and after lockstep's last granted tick; the
host's rule (protocol.messages.sample_ticks) gives every sample its tick. Python and C bridges alike."""

from __future__ import annotations

from collections.abc import Sequence

from emulator.assembly import build_bridge
from emulator.bus.bridge import Bridge
from protocol.codec import Decoder, encode
from protocol.constants import BRIDGE_ADDRESS, DeviceKind, TimeMode
from protocol.messages import Message, StreamConfig, Telemetry, WriteReply, WriteRequest, sample_ticks
from protocol.registers import by_name

BATCH = by_name("TELEMETRY_BATCH", DeviceKind.BRIDGE).address
TIME_MODE = by_name("TIME_MODE", DeviceKind.BRIDGE).address
CREDIT = by_name("CREDIT_TICKS", DeviceKind.BRIDGE).address


def send(bridge: Bridge, *requests: Message) -> list[bytes]:
    bridge.receive_bytes(b"".join(encode(r) for r in requests))
    return bridge.take_outgoing()


def decode(frames: Sequence[bytes]) -> list[Message]:
    decoder = Decoder()
    return [event for frame in frames for event in decoder.feed(frame)]  # type: ignore[misc]


def streaming(boards: int, batch: int, period: int = 1) -> Bridge:
    bridge = build_bridge(boards, None, "linear", seed=0)
    listed = list(reversed(bridge.board_addresses()))  # any order: the bridge sends them ascending
    replies = decode(send(bridge, WriteRequest(BRIDGE_ADDRESS, 1, [(BATCH, batch)]),
                          StreamConfig(BRIDGE_ADDRESS, 2, period, listed)))  # fmt: skip
    assert all(isinstance(r, WriteReply) for r in replies) and len(replies) == 2
    return bridge


def run(bridge: Bridge, ticks: int) -> tuple[list[Telemetry], list[bytes]]:
    frames: list[bytes] = []
    for _ in range(ticks):
        bridge.tick()
        frames += bridge.take_outgoing()
    telemetry = decode(frames)
    assert all(isinstance(t, Telemetry) for t in telemetry)
    return telemetry, frames  # type: ignore[return-value]


def ticks_of(telemetry: Sequence[Telemetry], period: int = 1) -> list[tuple[int, int]]:
    return [(s.board, t) for f in telemetry for s, t in zip(f.samples, sample_ticks(f, period), strict=True)]


def test_one_board_sends_four_ticks_a_frame_in_16_bytes_a_sample() -> None:
    bridge = streaming(1, 4)
    telemetry, frames = run(bridge, 12)
    assert [f.tick for f in telemetry] == [0, 4, 8] and [len(f.samples) for f in telemetry] == [4, 4, 4]
    assert ticks_of(telemetry) == [(0x10, t) for t in range(12)]
    assert sum(map(len, frames)) / 12 <= 16


def test_two_boards_send_two_ticks_a_frame_and_three_boards_one() -> None:
    telemetry, frames = run(streaming(2, 4), 6)
    assert [f.tick for f in telemetry] == [0, 2, 4]
    assert ticks_of(telemetry) == [(b, t) for t in range(6) for b in (0x10, 0x11)]
    assert sum(map(len, frames)) / 12 <= 16
    telemetry, _ = run(streaming(3, 4), 3)
    assert [f.tick for f in telemetry] == [0, 1, 2]
    assert ticks_of(telemetry) == [(b, t) for t in range(3) for b in (0x10, 0x11, 0x12)]


def test_a_batch_of_two_with_a_period_of_three() -> None:
    telemetry, _ = run(streaming(1, 2, period=3), 12)
    assert [f.tick for f in telemetry] == [0, 6]
    assert ticks_of(telemetry, 3) == [(0x10, t) for t in (0, 3, 6, 9)]


def test_a_tick_with_a_board_missing_goes_alone_after_the_ticks_held() -> None:
    bridge = streaming(2, 4)
    run(bridge, 3)  # ticks 0-1 sent, tick 2 held
    # for one tick the master waits no time at all for 0x11's answer: the busy answer, no sample
    slot = bridge.bus._slots[0x11]
    timeout_us = slot.timeout_us
    slot.answer_us, slot.timeout_us = 1, 0
    telemetry, _ = run(bridge, 1)
    slot.answer_us, slot.timeout_us = 0, timeout_us
    assert [(f.tick, [s.board for s in f.samples]) for f in telemetry] == [(2, [0x10, 0x11]), (3, [0x10])]
    telemetry, _ = run(bridge, 2)
    assert ticks_of(telemetry) == [(0x10, 4), (0x11, 4), (0x10, 5), (0x11, 5)]


def test_what_is_held_goes_out_on_a_stream_change_and_after_the_last_granted_tick() -> None:
    bridge = streaming(1, 4)
    run(bridge, 2)
    frames = decode(send(bridge, StreamConfig(BRIDGE_ADDRESS, 3, 1, [0x10])))
    assert [type(f) for f in frames] == [Telemetry, WriteReply]  # the ticks held first, then the reply
    assert ticks_of(frames[:1]) == [(0x10, 0), (0x10, 1)]  # type: ignore[arg-type]
    send(bridge, WriteRequest(BRIDGE_ADDRESS, 4, [(TIME_MODE, int(TimeMode.LOCKSTEP)), (CREDIT, 3)]))
    telemetry: list[Telemetry] = []
    while bridge.take_credit():
        telemetry += run(bridge, 1)[0]
    assert ticks_of(telemetry) == [(0x10, 2), (0x10, 3), (0x10, 4)]  # all three, though the frame holds 4
