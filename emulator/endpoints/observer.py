"""What a link that does not hold the bridge is answered: it may watch and read, never command.

One host holds the emulator's bridge and commands its boards (docs/protocol.md, "Ownership"); any number
of others may observe. An observer's requests never reach the bridge's firmware, so they feed no board's
watchdog and leave the bridge's reply cache (the holder's retries) alone:

- IdentifyRequest and ReadRequest are answered from the devices as they are: the bridge's registers by
  name, a board's or the fixture's by the same FORWARD transaction the bridge sends over the I2C bus, which
  reads and changes nothing (the watchdog is fed by the bridge's separate FEED, which is not sent);
- a KeepAlive without boards (a ping) is answered WriteReply with the device tick;
- on the emulator's observer endpoint, StreamConfig sets this link's own telemetry stream (its period and
  boards, sampled after every tick by the bus's SAMPLE transaction, with a frame sequence of its own),
  independent of the holder's; elsewhere a StreamConfig is a command;
- everything that commands (WriteRequest, SyncWrite, a KeepAlive listing boards, StreamConfig outside the
  observer endpoint) is answered ``ErrorReply(OTHER_HOST)`` echoing address and sequence, and nothing of
  it is applied.

This is simulation-only machinery, as the TCP endpoint itself is: a real bridge has one UART and one host,
and on real hardware observers attach through the owning program's fan-out (its MQTT bridge or dashboard).
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from typing import Protocol

from protocol import cobs, i2c
from protocol.codec import DELIMITER, encode, encode_body, encode_frame
from protocol.constants import (
    BOARD_SAMPLE_SIZE,
    BRIDGE_ADDRESS,
    CRC_RESIDUE,
    GENERAL_CALL_ADDRESS,
    MAX_TELEMETRY_SAMPLES,
    MIN_BODY,
    SEQUENCE_MODULUS,
    DeviceKind,
    ErrorCode,
    MessageType,
)
from protocol.crc import crc_register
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
    WriteReply,
)
from protocol.registers import by_name, find

_U32 = struct.Struct(">I")
_U32_MASK = 0xFFFF_FFFF
_SAMPLE_ANSWER = 1 + BOARD_SAMPLE_SIZE


class DeviceView(Protocol):
    """Read-only access to the emulated devices, as the app gives it (both firmwares have it)."""

    @property
    def tick_count(self) -> int: ...
    @property
    def boards(self) -> tuple[int, ...]: ...
    def bridge_register(self, address: int) -> int: ...
    def transfer(self, address: int, tx: bytes) -> bytes | None: ...


def is_command(message: Message) -> bool:
    """True for a request that changes a device or feeds a watchdog (what only the holder may send)."""
    if isinstance(message, KeepAlive):
        return bool(message.boards)
    return not isinstance(message, IdentifyRequest | ReadRequest)


def refusal(message: Message) -> bytes:
    """The encoded OTHER_HOST answer to ``message``."""
    address = GENERAL_CALL_ADDRESS if isinstance(message, SyncWrite) else message.address
    return encode(ErrorReply(address, message.seq, ErrorCode.OTHER_HOST))


class ObserverSession:
    """One observing link: answers its requests (see the module doc) and, when it asked for one, builds its
    own telemetry stream. ``own_stream``: the link is on the observer endpoint (StreamConfig is its own)."""

    __slots__ = ("_boards", "_devices", "_period", "_seq", "own_stream", "refused", "served")

    def __init__(self, devices: DeviceView, *, own_stream: bool) -> None:
        self._devices = devices
        self.own_stream = own_stream
        self._period = 0
        self._boards: tuple[int, ...] = ()
        self._seq = 0
        self.served = 0
        """Requests answered (reads, identifies, pings, stream settings)."""
        self.refused = 0
        """Commands answered OTHER_HOST."""

    @property
    def streaming(self) -> bool:
        """True while this link has a telemetry stream of its own."""
        return self._period > 0

    def answer(self, request: Message) -> bytes:
        """The encoded answer to one request of this link."""
        if isinstance(request, StreamConfig) and self.own_stream:
            self.served += 1
            return encode(self._configure(request))
        if is_command(request) or isinstance(request, StreamConfig):
            self.refused += 1
            return refusal(request)
        self.served += 1
        address, seq = request.address, request.seq
        if isinstance(request, KeepAlive):
            return encode(WriteReply(BRIDGE_ADDRESS, seq, self._devices.tick_count & _U32_MASK))
        if address == BRIDGE_ADDRESS:
            return encode(self._bridge(request))
        return self._forward(request)

    def _bridge(self, request: Message) -> Message:
        seq = request.seq
        if isinstance(request, IdentifyRequest):
            return self._bridge_identity(seq)
        assert isinstance(request, ReadRequest)
        values = []
        for register in request.registers:
            row = find(DeviceKind.BRIDGE, register)
            if row is None:
                return ErrorReply(BRIDGE_ADDRESS, seq, ErrorCode.UNKNOWN_REGISTER, register)
            if not row.readable:
                return ErrorReply(BRIDGE_ADDRESS, seq, ErrorCode.WRITE_ONLY, register)
            values.append((register, self._devices.bridge_register(register)))
        return ReadReply(BRIDGE_ADDRESS, seq, tuple(values))

    def _bridge_identity(self, seq: int) -> IdentifyReply:
        read = self._devices.bridge_register
        protocol = read(_register_address("PROTOCOL_VERSION"))
        firmware = read(_register_address("FIRMWARE_VERSION"))
        return IdentifyReply(
            BRIDGE_ADDRESS,
            seq,
            protocol >> 8,
            protocol & 0xFF,
            read(_register_address("DEVICE_KIND")),
            firmware >> 16,
            (firmware >> 8) & 0xFF,
            firmware & 0xFF,
            read(_register_address("BOARD_ID")),
            read(_register_address("CAPABILITIES")),
        )

    def _forward(self, request: Message) -> bytes:
        """A read or identify of a board or the fixture, as the bridge FORWARDs it (no FEED)."""
        address, seq = request.address, request.seq
        raw = self._devices.transfer(address, i2c.forward(encode_body(request)))
        if raw is None:
            return encode(ErrorReply(address, seq, ErrorCode.NO_SUCH_BOARD))
        try:
            body = i2c.answer_data(raw)
        except i2c.I2CFormatError:
            body = b""
        if len(body) < MIN_BODY or crc_register(body) != CRC_RESIDUE:
            return encode(ErrorReply(address, seq, ErrorCode.BUS_TIMEOUT))
        return cobs.encode(body) + DELIMITER

    def _configure(self, request: StreamConfig) -> Message:
        present = set(self._devices.boards)
        seen: set[int] = set()
        for board in request.boards:
            if board not in present:
                return ErrorReply(BRIDGE_ADDRESS, request.seq, ErrorCode.NO_SUCH_BOARD, board=board)
            if board in seen:
                return ErrorReply(BRIDGE_ADDRESS, request.seq, ErrorCode.BAD_VALUE, board=board)
            seen.add(board)
        self._period = request.period_ticks
        self._boards = tuple(request.boards)
        return WriteReply(BRIDGE_ADDRESS, request.seq, self._devices.tick_count & _U32_MASK)

    def telemetry(self, tick: int) -> list[bytes]:
        """The telemetry frames of this link's stream for the tick just run (index ``tick``): as the
        bridge's own, up to MAX_TELEMETRY_SAMPLES board-samples a frame; nothing when not due."""
        period = self._period
        if not period or tick % period:
            return []
        devices = self._devices
        boards: Sequence[int] = self._boards or devices.boards
        head = _U32.pack(tick & _U32_MASK)
        frames = []
        for start in range(0, len(boards), MAX_TELEMETRY_SAMPLES):
            payload = head
            for address in boards[start : start + MAX_TELEMETRY_SAMPLES]:
                raw = devices.transfer(address, i2c.SAMPLE_WRITE)
                if raw is not None and len(raw) == _SAMPLE_ANSWER and raw[0] == BOARD_SAMPLE_SIZE:
                    payload += raw[1:]
            frames.append(encode_frame(BRIDGE_ADDRESS, MessageType.TELEMETRY, self._seq, payload))
            self._seq = (self._seq + 1) % SEQUENCE_MODULUS
        return frames


def _register_address(name: str) -> int:
    return by_name(name, DeviceKind.BRIDGE).address
