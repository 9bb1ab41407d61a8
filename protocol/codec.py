"""Bytes <-> messages, sans-I/O (h11 style): ``encode(message) -> bytes``, ``Decoder.feed(data) -> events``.

Frame on the wire: COBS(body) 0x00, body = [address u8][type u8][seq u8][length u8][payload][CRC-16
big-endian], ``length`` the payload's byte count and the CRC (CRC-16/GENIBUS) over everything before it, at
most 64 bytes on the wire. Multi-byte fields big-endian. Register values always travel as 4 bytes (i32, or
u32 for u32 registers).

The decoder never raises: every frame gives either one message or one ``FrameError`` event with a specific
``kind`` and the number of bytes it consumed, it resynchronises at the next 0x00, and it holds at most one
maximum-size frame (a longer run is discarded and reported once, as ``oversize``, at its delimiter).
A lone 0x00 (empty frame) is ignored: a sender may prefix one to flush a receiver's partial frame.
"""

from __future__ import annotations

import struct
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Final

from protocol import cobs
from protocol.constants import (
    CRC_RESIDUE,
    CRC_SIZE,
    ERROR_REPLY_SIZE,
    GENERAL_CALL_ADDRESS,
    HEADER_SIZE,
    IDENTIFY_REPLY_SIZE,
    LENGTH_OFFSET,
    MAX_BODY,
    MAX_ENCODED_FRAME,
    MAX_KEEPALIVE_BOARDS,
    MIN_BODY,
    REGISTER_VALUE_SIZE,
    STREAM_HEADER_SIZE,
    SYNC_ENTRY_SIZE,
    SYNC_HEADER_SIZE,
    TELEMETRY_HEADER_SIZE,
    WIRE_VALUE_SIZE,
    WRITE_REPLY_SIZE,
    ErrorCode,
    MessageType,
)
from protocol.crc import crc16, crc_register
from protocol.errors import EncodeError, MessageError
from protocol.messages import (
    MESSAGE_CLASSES,
    BoardSample,
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    KeepAlive,
    Message,
    ReadReply,
    ReadRequest,
    RegisterValue,
    StreamConfig,
    SyncEntry,
    SyncWrite,
    Telemetry,
    WriteReply,
    WriteRequest,
)
from protocol.registers import device_kind_for_address, wire_signed

DELIMITER: Final = b"\x00"

_IDENTIFY = struct.Struct(">BBBBBBIH")
_U32 = struct.Struct(">I")
_U16 = struct.Struct(">H")
_ERROR = struct.Struct(">BBB")
_SAMPLE = struct.Struct(">BhhhhBBB")
_VALUE_SIGNED = struct.Struct(">i")
_VALUE_UNSIGNED = struct.Struct(">I")

if _IDENTIFY.size != IDENTIFY_REPLY_SIZE or _ERROR.size != ERROR_REPLY_SIZE or _U32.size != WRITE_REPLY_SIZE:
    raise ImportError("payload structs disagree with protocol.constants")


class FrameErrorKind(StrEnum):
    """Why a frame was dropped."""

    COBS_ERROR = "cobs_error"
    """The bytes between two delimiters are not valid COBS."""
    TOO_SHORT = "too_short"
    """The body is shorter than header + CRC (6 bytes): a truncated frame."""
    BAD_CRC = "bad_crc"
    """The CRC does not match: corrupted or truncated."""
    LENGTH_MISMATCH = "length_mismatch"
    """The CRC matches but the header's length byte disagrees with the body: bytes lost or gained."""
    OVERSIZE = "oversize"
    """More than 63 bytes before a delimiter; discarded up to it."""
    UNKNOWN_MESSAGE = "unknown_message"
    """Intact frame of a message type this decoder does not accept."""
    BAD_PAYLOAD_LENGTH = "bad_payload_length"
    """Intact frame whose payload length does not fit its message type."""
    BAD_ADDRESS = "bad_address"
    """Intact frame at an address that is not valid for its message type (or reserved)."""
    BAD_FIELD = "bad_field"
    """Intact frame with a field out of its range (e.g. a u32 value for a signed register)."""


_REPLY_CODES: Final[dict[FrameErrorKind, ErrorCode]] = {
    FrameErrorKind.UNKNOWN_MESSAGE: ErrorCode.UNKNOWN_MESSAGE,
    FrameErrorKind.BAD_PAYLOAD_LENGTH: ErrorCode.BAD_LENGTH,
    FrameErrorKind.BAD_ADDRESS: ErrorCode.BAD_ADDRESS,
    FrameErrorKind.BAD_FIELD: ErrorCode.BAD_VALUE,
}


@dataclass(frozen=True, slots=True)
class FrameError:
    """A dropped frame. ``size``: bytes it consumed including its delimiter. ``address``, ``seq`` and
    ``message_type`` are set when the CRC was good (the header is trustworthy), else None."""

    kind: FrameErrorKind
    size: int
    address: int | None = None
    seq: int | None = None
    message_type: int | None = None
    detail: str = ""

    @property
    def reply_code(self) -> ErrorCode | None:
        """The ErrorReply code a device answers with (echoing address and seq), or None: no reply.

        Only intact frames (good CRC) at an address a reply can carry get an answer.
        """
        code = _REPLY_CODES.get(self.kind)
        if code is None or self.address is None:
            return None
        if self.address != GENERAL_CALL_ADDRESS and device_kind_for_address(self.address) is None:
            return None
        return code


Event = Message | FrameError
"""What ``Decoder.feed`` returns items of."""


class _PayloadLengthError(Exception):
    pass


# --- encoding ------------------------------------------------------------------------------------------


def _pack_value(kind_address: int, register: int, value: int) -> bytes:
    packer = (
        _VALUE_SIGNED if wire_signed(device_kind_for_address(kind_address), register) else _VALUE_UNSIGNED
    )
    return packer.pack(value)


def _pack_identify_reply(m: IdentifyReply) -> bytes:
    return _IDENTIFY.pack(
        m.protocol_major,
        m.protocol_minor,
        m.device_kind,
        m.firmware_major,
        m.firmware_minor,
        m.firmware_patch,
        m.board_id,
        m.capabilities,
    )


def _pack_pairs(address: int, pairs: Iterable[RegisterValue]) -> bytes:
    return b"".join(bytes((reg,)) + _pack_value(address, reg, value) for reg, value in pairs)


def _pack_sync(m: SyncWrite) -> bytes:
    entries = b"".join(bytes((board, reg)) + _pack_value(board, reg, value) for board, reg, value in m.writes)
    return _U32.pack(m.at_tick) + entries


def _pack_telemetry(m: Telemetry) -> bytes:
    pack = _SAMPLE.pack
    return _U32.pack(m.tick) + b"".join(
        pack(s.board, s.position_counts, s.force_count, s.pwm, s.setpoint, s.mode, s.status, s.faults)
        for s in m.samples
    )


_PACKERS: Final[dict[type, Callable[..., bytes]]] = {
    IdentifyRequest: lambda m: b"",
    IdentifyReply: _pack_identify_reply,
    ReadRequest: lambda m: bytes(m.registers),
    ReadReply: lambda m: _pack_pairs(m.address, m.values),
    WriteRequest: lambda m: _pack_pairs(m.address, m.writes),
    WriteReply: lambda m: _U32.pack(m.tick),
    ErrorReply: lambda m: _ERROR.pack(int(m.code), m.register, m.board),
    SyncWrite: _pack_sync,
    StreamConfig: lambda m: _U16.pack(m.period_ticks) + bytes(m.boards),
    KeepAlive: lambda m: bytes(m.boards),
    Telemetry: _pack_telemetry,
}


def frame_body(address: int, message_type: int, seq: int, payload: bytes) -> bytes:
    """Header (with the payload length) + payload + CRC-16 (big-endian): the body before COBS. Raises
    EncodeError if too long."""
    if not (0 <= address <= 0xFF and 0 <= message_type <= 0xFF and 0 <= seq <= 0xFF):
        raise EncodeError(f"header fields must be u8: address={address}, type={message_type}, seq={seq}")
    size = HEADER_SIZE + len(payload) + CRC_SIZE
    if size > MAX_BODY:
        raise EncodeError(f"frame body of {size} bytes exceeds {MAX_BODY} (payload {len(payload)} bytes)")
    body = bytes((address, message_type, seq, len(payload))) + payload
    return body + crc16(body).to_bytes(CRC_SIZE, "big")


def encode_frame(address: int, message_type: int, seq: int, payload: bytes) -> bytes:
    """A complete wire frame (COBS + delimiter) from raw header fields and payload."""
    return cobs.encode(frame_body(address, message_type, seq, payload)) + DELIMITER


def encode_body(message: Message) -> bytes:
    """The frame body of ``message`` (header, payload, CRC) before COBS."""
    packer = _PACKERS.get(type(message))
    if packer is None:
        raise EncodeError(f"not a protocol message: {type(message).__name__}")
    return frame_body(message.address, message.TYPE, message.seq, packer(message))


def encode(message: Message) -> bytes:
    """``message`` as bytes for the wire: COBS-encoded body and the 0x00 delimiter (at most 64 bytes)."""
    return cobs.encode(encode_body(message)) + DELIMITER


# --- decoding ------------------------------------------------------------------------------------------


def _expect_length(payload: bytes, size: int) -> None:
    if len(payload) != size:
        raise _PayloadLengthError(f"payload is {len(payload)} bytes, expected {size}")


def _expect_multiple(payload: bytes, header: int, item: int) -> int:
    body = len(payload) - header
    if body < 0 or body % item:
        raise _PayloadLengthError(f"payload is {len(payload)} bytes, expected {header} + k * {item}")
    return body // item


def _unpack_value(kind_address: int, register: int, raw: bytes) -> int:
    signed = wire_signed(device_kind_for_address(kind_address), register)
    return int.from_bytes(raw, "big", signed=signed)


def _unpack_pairs(address: int, payload: bytes) -> list[RegisterValue]:
    count = _expect_multiple(payload, 0, REGISTER_VALUE_SIZE)
    pairs = []
    for i in range(count):
        at = i * REGISTER_VALUE_SIZE
        reg = payload[at]
        pairs.append(
            RegisterValue(reg, _unpack_value(address, reg, payload[at + 1 : at + 1 + WIRE_VALUE_SIZE]))
        )
    return pairs


def _parse_identify_request(address: int, seq: int, payload: bytes) -> Message:
    _expect_length(payload, 0)
    return IdentifyRequest(address, seq)


def _parse_identify_reply(address: int, seq: int, payload: bytes) -> Message:
    _expect_length(payload, IDENTIFY_REPLY_SIZE)
    return IdentifyReply(address, seq, *_IDENTIFY.unpack(payload))


def _parse_read_request(address: int, seq: int, payload: bytes) -> Message:
    return ReadRequest(address, seq, tuple(payload))


def _parse_read_reply(address: int, seq: int, payload: bytes) -> Message:
    return ReadReply(address, seq, _unpack_pairs(address, payload))


def _parse_write_request(address: int, seq: int, payload: bytes) -> Message:
    return WriteRequest(address, seq, _unpack_pairs(address, payload))


def _parse_write_reply(address: int, seq: int, payload: bytes) -> Message:
    _expect_length(payload, WRITE_REPLY_SIZE)
    return WriteReply(address, seq, _U32.unpack(payload)[0])


def _parse_error_reply(address: int, seq: int, payload: bytes) -> Message:
    _expect_length(payload, ERROR_REPLY_SIZE)
    code, register, board = _ERROR.unpack(payload)
    return ErrorReply(address, seq, code, register, board)


def _parse_sync_write(address: int, seq: int, payload: bytes) -> Message:
    count = _expect_multiple(payload, SYNC_HEADER_SIZE, SYNC_ENTRY_SIZE)
    entries = []
    for i in range(count):
        at = SYNC_HEADER_SIZE + i * SYNC_ENTRY_SIZE
        board, reg = payload[at], payload[at + 1]
        entries.append(
            SyncEntry(board, reg, _unpack_value(board, reg, payload[at + 2 : at + SYNC_ENTRY_SIZE]))
        )
    return SyncWrite(address, seq, _U32.unpack_from(payload)[0], entries)


def _parse_stream_config(address: int, seq: int, payload: bytes) -> Message:
    _expect_multiple(payload, STREAM_HEADER_SIZE, 1)
    return StreamConfig(address, seq, _U16.unpack_from(payload)[0], tuple(payload[STREAM_HEADER_SIZE:]))


def _parse_keepalive(address: int, seq: int, payload: bytes) -> Message:
    if len(payload) > MAX_KEEPALIVE_BOARDS:
        raise _PayloadLengthError(f"payload is {len(payload)} bytes, at most {MAX_KEEPALIVE_BOARDS}")
    return KeepAlive(address, seq, tuple(payload))


def _parse_telemetry(address: int, seq: int, payload: bytes) -> Message:
    _expect_multiple(payload, TELEMETRY_HEADER_SIZE, _SAMPLE.size)
    make = BoardSample._from_wire
    samples = tuple(make(fields) for fields in _SAMPLE.iter_unpack(payload[TELEMETRY_HEADER_SIZE:]))
    return Telemetry(address, seq, _U32.unpack_from(payload)[0], samples)


_PARSERS: Final[dict[int, Callable[[int, int, bytes], Message]]] = {
    MessageType.IDENTIFY_REQUEST: _parse_identify_request,
    MessageType.IDENTIFY_REPLY: _parse_identify_reply,
    MessageType.READ_REQUEST: _parse_read_request,
    MessageType.READ_REPLY: _parse_read_reply,
    MessageType.WRITE_REQUEST: _parse_write_request,
    MessageType.WRITE_REPLY: _parse_write_reply,
    MessageType.ERROR_REPLY: _parse_error_reply,
    MessageType.SYNC_WRITE: _parse_sync_write,
    MessageType.STREAM_CONFIG: _parse_stream_config,
    MessageType.KEEPALIVE: _parse_keepalive,
    MessageType.TELEMETRY: _parse_telemetry,
}
if set(_PARSERS) != set(MESSAGE_CLASSES) or set(_PACKERS) != set(MESSAGE_CLASSES.values()):
    raise ImportError("codec tables do not cover every message type")


def decode_body(body: bytes, accept: frozenset[int] | None = None) -> Message | FrameError:
    """Decode one frame body (after COBS); never raises. ``size`` of a FrameError is len(body) here."""
    size = len(body)
    if size < MIN_BODY:
        return FrameError(FrameErrorKind.TOO_SHORT, size, detail=f"body of {size} bytes, minimum {MIN_BODY}")
    if crc_register(body) != CRC_RESIDUE:
        return FrameError(FrameErrorKind.BAD_CRC, size)
    carried = size - HEADER_SIZE - CRC_SIZE
    if body[LENGTH_OFFSET] != carried:
        detail = f"length byte {body[LENGTH_OFFSET]}, body holds {carried} payload bytes"
        return FrameError(FrameErrorKind.LENGTH_MISMATCH, size, detail=detail)
    address, message_type, seq = body[0], body[1], body[2]
    parser = _PARSERS.get(message_type)
    if parser is None or (accept is not None and message_type not in accept):
        return FrameError(FrameErrorKind.UNKNOWN_MESSAGE, size, address, seq, message_type,
                          f"message type {message_type:#04x}")  # fmt: skip
    try:
        return parser(address, seq, body[HEADER_SIZE:-CRC_SIZE])
    except _PayloadLengthError as exc:
        kind, detail = FrameErrorKind.BAD_PAYLOAD_LENGTH, str(exc)
    except MessageError as exc:
        bad_count = exc.field in ("registers", "values", "writes", "boards", "samples")
        if exc.field == "address":
            kind = FrameErrorKind.BAD_ADDRESS
        elif bad_count:
            kind = FrameErrorKind.BAD_PAYLOAD_LENGTH
        else:
            kind = FrameErrorKind.BAD_FIELD
        detail = str(exc)
    except Exception as exc:  # the decoder never raises; an unforeseen parse failure is a bad field
        kind, detail = FrameErrorKind.BAD_FIELD, f"{type(exc).__name__}: {exc}"
    return FrameError(kind, size, address, seq, message_type, detail)


@dataclass(slots=True)
class DecoderStats:
    """Counters of one Decoder: intact messages, errors by kind, bytes fed."""

    frames_ok: int = 0
    bytes_in: int = 0
    errors: Counter[FrameErrorKind] = field(default_factory=Counter)

    @property
    def crc_errors(self) -> int:
        """Frames dropped for a bad CRC."""
        return self.errors[FrameErrorKind.BAD_CRC]

    @property
    def framing_errors(self) -> int:
        """Frames dropped for any other reason."""
        return sum(self.errors.values()) - self.crc_errors

    @property
    def total_errors(self) -> int:
        """All dropped frames."""
        return sum(self.errors.values())


class Decoder:
    """Incremental frame decoder: feed it any chunks, get messages and FrameError events in order.

    ``accept``: message types to decode (e.g. ``protocol.constants.REQUEST_TYPES`` on a device); other
    intact frames give ``unknown_message``. None accepts every type.
    """

    __slots__ = ("_accept", "_buffer", "_discarded", "_discarding", "stats")

    def __init__(self, accept: Iterable[int] | None = None) -> None:
        self._accept: frozenset[int] | None = None if accept is None else frozenset(int(t) for t in accept)
        self._buffer = bytearray()
        self._discarding = False
        self._discarded = 0
        self.stats = DecoderStats()

    @property
    def frames_ok(self) -> int:
        """Messages decoded so far."""
        return self.stats.frames_ok

    @property
    def crc_errors(self) -> int:
        """Frames dropped for a bad CRC."""
        return self.stats.crc_errors

    @property
    def framing_errors(self) -> int:
        """Frames dropped for any reason other than the CRC."""
        return self.stats.framing_errors

    @property
    def pending(self) -> int:
        """Bytes held of a frame not yet delimited (at most 63 while not discarding)."""
        return len(self._buffer)

    def reset(self) -> None:
        """Drop any partial frame (counters are kept)."""
        self._buffer.clear()
        self._discarding = False
        self._discarded = 0

    def feed(self, data: bytes | bytearray | memoryview) -> list[Event]:
        """Consume ``data``; return the events of every frame it completes. Never raises."""
        if not isinstance(data, bytes):
            data = bytes(data)
        stats = self.stats
        stats.bytes_in += len(data)
        events: list[Event] = []
        buffer = self._buffer
        start = 0
        while True:
            end = data.find(0, start)
            if end < 0:
                self._hold(data, start)
                return events
            event: Event | None
            if self._discarding:
                size = self._discarded + end - start + 1
                event = FrameError(
                    FrameErrorKind.OVERSIZE, size, detail=f"{size - 1} bytes before the delimiter"
                )
                self._discarding = False
                self._discarded = 0
            elif len(buffer) + end - start > MAX_ENCODED_FRAME:  # too long: never copied
                size = len(buffer) + end - start + 1
                event = FrameError(
                    FrameErrorKind.OVERSIZE, size, detail=f"{size - 1} bytes before the delimiter"
                )
                buffer.clear()
            elif buffer:
                buffer += data[start:end]
                event = self._decode(bytes(buffer))
                buffer.clear()
            elif end > start:
                event = self._decode(data[start:end])
            else:
                event = None  # a lone delimiter: ignored
            start = end + 1
            if event is None:
                continue
            if type(event) is FrameError:
                stats.errors[event.kind] += 1
            else:
                stats.frames_ok += 1
            events.append(event)

    def _hold(self, data: bytes, start: int) -> None:
        """Keep the undelimited tail data[start:]; past one maximum frame, only count it."""
        tail = len(data) - start
        if self._discarding:
            self._discarded += tail
            return
        buffer = self._buffer
        if len(buffer) + tail > MAX_ENCODED_FRAME:
            self._discarding = True
            self._discarded = len(buffer) + tail
            buffer.clear()
            return
        buffer += data[start:]

    def _decode(self, encoded: bytes) -> Event:
        """One delimited frame (at most MAX_ENCODED_FRAME bytes) to its event."""
        size = len(encoded) + 1
        try:
            body = cobs.decode(encoded)
        except cobs.CobsDecodeError as exc:
            return FrameError(FrameErrorKind.COBS_ERROR, size, detail=str(exc))
        result = decode_body(body, self._accept)
        if isinstance(result, FrameError):
            return FrameError(
                result.kind, size, result.address, result.seq, result.message_type, result.detail
            )
        return result
