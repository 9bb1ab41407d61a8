"""BoardClient edge cases against a scripted device on a real pty: retries reuse the same sequence and
bytes (applied once), lost and late replies, no answer, refused writes, version mismatch, telemetry
losses and consumer drops, a device that disappears mid-request."""

from __future__ import annotations

import asyncio
import binascii
import itertools
import os
import struct
from collections.abc import AsyncIterator

import pytest
from pty_peer import PtyPeer

from bench.client import BoardClient
from bench.errors import (
    DeviceDisconnected,
    DeviceError,
    FixtureAbsent,
    IncompatibleProtocol,
    InvalidRegisterValue,
    NoAnswer,
)
from protocol import cobs
from protocol.codec import encode
from protocol.constants import (
    BRIDGE_ADDRESS,
    FIXTURE_ADDRESS,
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    DeviceKind,
    ErrorCode,
    MessageType,
    Mode,
    TimeMode,
)
from protocol.legacy import identify_request_v1
from protocol.messages import (
    BoardSample,
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    Message,
    ReadReply,
    ReadRequest,
    StreamConfig,
    Telemetry,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name

BOARD = 0x10
FAST = {"attempts": 3, "backoff": 1.5, "reply_margin_s": 0.05}


class FakeBoards:
    """Register files of a bridge and one actuator board, answering like the firmware would."""

    def __init__(self, protocol: tuple[int, int] = (PROTOCOL_MAJOR, PROTOCOL_MINOR)) -> None:
        self.protocol = protocol
        self.values = {
            BRIDGE_ADDRESS: {by_name("TIME_MODE", DeviceKind.BRIDGE).address: int(TimeMode.REALTIME)},
            BOARD: {by_name("MODE").address: 0, by_name("POSITION_SETPOINT").address: 10_000},
        }
        self.silent: set[int] = set()
        self.absent: set[int] = set()
        self.refuse: dict[int, ErrorReply] = {}
        self.tick = 1234

    def __call__(self, request: Message) -> Message | None:
        address = request.address
        if address in self.silent:
            return None
        if address in self.absent:  # the bridge answers for a board that does not acknowledge on I2C
            return ErrorReply(address, request.seq, ErrorCode.NO_SUCH_BOARD)
        if isinstance(request, IdentifyRequest):
            kind = DeviceKind.BRIDGE if address == BRIDGE_ADDRESS else DeviceKind.ACTUATOR
            return IdentifyReply(address, request.seq, *self.protocol, int(kind), 1, 2, 3, 77, 0)
        if isinstance(request, ReadRequest):
            regs = self.values[address]
            return ReadReply(address, request.seq, [(r, regs.get(r, 0)) for r in request.registers])
        if isinstance(request, WriteRequest):
            if address in self.refuse:
                error = self.refuse[address]
                return ErrorReply(address, request.seq, error.code, error.register)
            for register, value in request.writes:
                self.values[address][register] = value
            return WriteReply(address, request.seq, self.tick)
        if isinstance(request, StreamConfig):
            return WriteReply(address, request.seq, self.tick)
        return None


@pytest.fixture
async def device() -> AsyncIterator[tuple[PtyPeer, FakeBoards]]:
    boards = FakeBoards()
    peer = PtyPeer(boards)
    yield peer, boards
    peer.close()


async def _client(peer: PtyPeer) -> BoardClient:
    return await BoardClient.connect(peer.path, **FAST)


async def test_retry_resends_identical_bytes_and_is_applied_once(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, boards = device
    async with await _client(peer) as client:
        await client.identify(BOARD)
        before = len(peer.received)
        peer.drop_next_replies = 1  # the board applies the write, its reply is lost on the way back
        tick = await client.write(BOARD, {"POSITION_SETPOINT": 123.45})
        sent = peer.received[before:]
        assert len(sent) == 2 and sent[0] == sent[1]  # same sequence, same bytes
        assert encode(sent[0]) == encode(sent[1])
        writes = [m for m in peer.applied if isinstance(m, WriteRequest)]
        assert len(writes) == 1  # answered from the reply cache the second time
        assert boards.values[BOARD][by_name("POSITION_SETPOINT").address] == 12_345
        assert tick == boards.tick
        assert client.request_stats.retries == 1


async def test_consecutive_requests_use_new_sequences(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, _ = device
    async with await _client(peer) as client:
        for _ in range(300):  # wraps the u8 sequence
            await client.read_raw(BOARD, ["MODE"])
        seqs = [m.seq for m in peer.received]
        assert all((b - a) % 256 == 1 for a, b in itertools.pairwise(seqs))


async def test_late_reply_with_an_old_sequence_is_ignored(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, _ = device
    async with await _client(peer) as client:
        seq = client._require_channel().next_sequence()
        peer.send(encode(ReadReply(BOARD, (seq - 1) % 256, [(by_name("MODE").address, 5)])))
        values = await client.read_raw(BOARD, ["MODE"])
        assert values == {"MODE": 0}
        assert client.request_stats.stale_replies == 1


async def test_silent_board_raises_no_answer_after_every_attempt(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, boards = device
    boards.silent.add(BOARD)
    async with await _client(peer) as client:
        before = len(peer.received)
        with pytest.raises(NoAnswer, match=r"no answer from 0x10 .* after 3 attempts"):
            await client.identify(BOARD)
        assert len(peer.received) - before == 3
        assert client.request_stats.no_answer == 1


async def test_refused_write_raises_device_error_with_code_and_register(
    device: tuple[PtyPeer, FakeBoards],
) -> None:
    peer, boards = device
    register = by_name("MODE").address
    boards.refuse[BOARD] = ErrorReply(BOARD, 0, ErrorCode.FAULT_ACTIVE, register)
    async with await _client(peer) as client:
        with pytest.raises(DeviceError) as info:
            await client.write(BOARD, {"MODE": int(Mode.POSITION)})
    assert info.value.code == ErrorCode.FAULT_ACTIVE and info.value.code_name == "FAULT_ACTIVE"
    assert info.value.register == "MODE" and info.value.address == BOARD
    assert "FAULT_ACTIVE" in str(info.value) and "MODE" in str(info.value)


async def test_out_of_range_value_is_refused_before_sending(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, _ = device
    async with await _client(peer) as client:
        await client.identify(BOARD)
        before = len(peer.received)
        with pytest.raises(InvalidRegisterValue, match="POSITION_SETPOINT") as info:
            await client.write(BOARD, {"POSITION_SETPOINT": 250.0})  # stroke is 200 mm
        assert info.value.code == ErrorCode.OUT_OF_RANGE
        assert len(peer.received) == before


async def test_incompatible_protocol_major_names_both_versions() -> None:
    peer = PtyPeer(FakeBoards(protocol=(PROTOCOL_MAJOR + 1, 0)))
    try:
        with pytest.raises(IncompatibleProtocol) as info:
            await BoardClient.connect(peer.path, **FAST)
        text = str(info.value)
        assert f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}" in text and f"{PROTOCOL_MAJOR + 1}.0" in text
    finally:
        peer.close()


class Protocol1Bridge(PtyPeer):
    """A board of protocol 1 behind the pty: it drops protocol 2 frames at its CRC and answers only a
    protocol 1 IdentifyRequest, in protocol 1 framing."""

    def __init__(self) -> None:
        super().__init__(lambda request: None)
        self.answered = 0

    def _readable(self) -> None:
        try:
            data = os.read(self.master, 4096)
        except OSError:
            return
        for frame in data.split(b"\x00"):
            if frame and frame == identify_request_v1(BRIDGE_ADDRESS, 0)[:-1]:
                body = bytes((BRIDGE_ADDRESS, int(MessageType.IDENTIFY_REPLY), 0))
                body += struct.pack(">BBBBBBIH", 1, 0, int(DeviceKind.BRIDGE), 1, 0, 0, 0x1001, 0xE0)
                body += binascii.crc_hqx(body, 0xFFFF).to_bytes(2, "big")
                self.send(cobs.encode(body) + b"\x00")
                self.answered += 1


async def test_a_protocol_1_board_is_refused_naming_both_versions() -> None:
    peer = Protocol1Bridge()
    try:
        with pytest.raises(IncompatibleProtocol) as info:
            await BoardClient.connect(peer.path, **FAST)
        assert peer.answered == 1
        assert "protocol 1.0" in str(info.value) and f"protocol {PROTOCOL_MAJOR}.{PROTOCOL_MINOR}" in str(
            info.value
        )
    finally:
        peer.close()


async def test_port_with_no_board_behind_it_is_no_answer() -> None:
    peer = PtyPeer(lambda request: None)
    try:
        with pytest.raises(NoAnswer, match="is this a pneumo-hil board"):
            await BoardClient.connect(peer.path, **FAST)
    finally:
        peer.close()


async def test_device_gone_mid_request_raises_device_disconnected(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, boards = device
    client = await _client(peer)
    boards.silent.add(BOARD)
    request = asyncio.create_task(client.identify(BOARD))
    await asyncio.sleep(0.02)
    peer.close()
    with pytest.raises(DeviceDisconnected, match=f"device disconnected: {peer.path}"):
        await asyncio.wait_for(request, 2.0)
    with pytest.raises(DeviceDisconnected):
        await client.read(BOARD, ["MODE"])
    await client.close()


def _telemetry(seq: int, tick: int, position_counts: int = 100) -> bytes:
    sample = BoardSample(BOARD, position_counts, 0, 10, 5_000, int(Mode.POSITION), 1, 0)
    return encode(Telemetry(BRIDGE_ADDRESS, seq, tick, [sample]))


async def _next_n(stream: object, n: int) -> list:
    return [await stream.get(2.0) for _ in range(n)]  # type: ignore[attr-defined]


async def test_telemetry_gap_counts_lost_samples_from_sequence_and_ticks(
    device: tuple[PtyPeer, FakeBoards],
) -> None:
    peer, _ = device
    async with await _client(peer) as client:
        await client.configure_stream(1, [BOARD])
        async with client.telemetry(BOARD) as stream:
            for seq, tick in ((7, 100), (8, 101), (11, 104), (12, 105)):
                peer.send(_telemetry(seq, tick, position_counts=tick))
            samples = await _next_n(stream, 4)
        assert [s.tick for s in samples] == [100, 101, 104, 105]
        assert samples[0].position_mm == pytest.approx(1.0)
        assert samples[0].setpoint == pytest.approx(50.0)  # position mode: counts of 0.01 mm
        assert samples[1].gap is None
        gap = samples[2].gap
        assert gap is not None and (gap.first_tick, gap.last_tick, gap.link_lost, gap.dropped) == (
            102,
            103,
            2,
            0,
        )
        stats = client.telemetry_stats()
        assert stats.frames_lost == 2 and stats.samples_lost == {BOARD: 2}


async def test_slow_consumer_drops_are_counted_apart_from_link_losses(
    device: tuple[PtyPeer, FakeBoards],
) -> None:
    peer, _ = device
    async with await _client(peer) as client:
        await client.configure_stream(1, [BOARD])
        async with client.telemetry(BOARD, capacity=2) as stream, client.telemetry(BOARD) as other:
            for k in range(6):
                peer.send(_telemetry(k, 10 + k))
            await _next_n(other, 6)  # the second consumer keeps up: everything arrived
            first = await _next_n(stream, 2)
            peer.send(_telemetry(6, 16))
            late = await stream.get(2.0)
        assert [s.tick for s in first] == [10, 11]
        assert stream.dropped == 4 and stream.link_lost == 0
        assert late.tick == 16 and late.gap is not None
        assert (late.gap.first_tick, late.gap.last_tick, late.gap.dropped, late.gap.link_lost) == (
            12,
            15,
            4,
            0,
        )
        assert other.dropped == 0
        assert client.telemetry_stats().frames_lost == 0


async def test_no_fixture_on_real_hardware(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, boards = device
    boards.absent.add(FIXTURE_ADDRESS)
    async with await _client(peer) as client:
        assert await client.fixture_present() is False
        with pytest.raises(FixtureAbsent, match="ask the operator"):
            await client.set_payload_kg(BOARD, 3.0)
        assert not any(isinstance(m, WriteRequest) and m.address == FIXTURE_ADDRESS for m in peer.received)


async def test_a_silent_fixture_on_a_clean_link_is_absent(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, boards = device
    boards.silent.add(FIXTURE_ADDRESS)  # a bench wired without a bridge: nobody answers that address
    async with await _client(peer) as client:
        await client.identify(BOARD)
        assert await client.fixture_present() is False


async def test_a_silent_fixture_on_a_link_losing_frames_names_the_link(
    device: tuple[PtyPeer, FakeBoards],
) -> None:
    peer, boards = device
    boards.silent.add(FIXTURE_ADDRESS)
    async with await _client(peer) as client:
        peer.drop_next_replies = 1  # an earlier request needed a retry: the link loses frames
        await client.identify(BOARD)
        with pytest.raises(NoAnswer, match="the link is losing frames"):
            await client.fixture_present()


async def test_a_frame_of_several_ticks_gives_each_sample_its_tick_and_no_gap(
    device: tuple[PtyPeer, FakeBoards],
) -> None:
    peer, boards = device
    async with await _client(peer) as client:
        await client.configure_stream(1, [BOARD])
        assert boards.values[BRIDGE_ADDRESS][by_name("TELEMETRY_BATCH", DeviceKind.BRIDGE).address] == 4
        async with client.telemetry(BOARD) as stream:
            batched = [BoardSample(BOARD, 100 + k, 0, 10, 5_000, int(Mode.POSITION), 1, 0) for k in range(4)]
            peer.send(encode(Telemetry(BRIDGE_ADDRESS, 0, 40, batched)))
            peer.send(_telemetry(1, 44, 104))
            got = await _next_n(stream, 5)
        assert [(s.tick, s.position_mm) for s in got] == [(40 + k, (100 + k) / 100) for k in range(5)]
        assert all(s.gap is None for s in got[1:]) and client.telemetry_stats().samples_lost == {}


async def test_a_bridge_without_batching_streams_a_frame_per_tick(device: tuple[PtyPeer, FakeBoards]) -> None:
    peer, boards = device
    boards.refuse[BRIDGE_ADDRESS] = ErrorReply(BRIDGE_ADDRESS, 0, ErrorCode.UNKNOWN_REGISTER, 0x16)
    async with await _client(peer) as client:
        await client.configure_stream(1, [BOARD])  # the refused TELEMETRY_BATCH is no error
        assert any(isinstance(m, StreamConfig) for m in peer.received)
