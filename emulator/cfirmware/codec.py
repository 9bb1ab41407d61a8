"""The C codec through ctypes: ``CDecoder.feed(bytes) -> events`` and ``encode(message) -> bytes``.

The events are the Python codec's own types (``protocol.messages`` messages and ``protocol.codec.FrameError``)
built from what the C accessors return, so a test can compare the two implementations event by event.
The C structs are mirrored here; :func:`library` checks every mirror's size against the C ``sizeof`` once.
"""

from __future__ import annotations

import ctypes
from collections.abc import Sequence
from functools import lru_cache
from typing import Final

from emulator.cfirmware.build import build_shared_library
from protocol import messages as m
from protocol.codec import FrameError, FrameErrorKind
from protocol.constants import MessageType
from protocol.registers import device_kind_for_address

u8, u16, u32, i16 = ctypes.c_uint8, ctypes.c_uint16, ctypes.c_uint32, ctypes.c_int16
MAX_WIRE: Final = 64
ACCEPT_ALL: Final = 0
ACCEPT_REQUESTS: Final = 1
_NO_KIND: Final = 0xFF
"""Kind byte for an address with no device kind (general call, reserved): values travel signed."""


class Frame(ctypes.Structure):
    _fields_ = [("address", u8), ("type", u8), ("seq", u8), ("payload_len", u8), ("count", u8),
                ("payload", ctypes.POINTER(u8))]  # fmt: skip


class Event(ctypes.Structure):
    _fields_ = [("kind", u8), ("has_header", u8), ("reply_code", u8), ("size", u32), ("frame", Frame)]


class RegVal(ctypes.Structure):
    _fields_ = [("reg", u8), ("raw", u32)]


class SyncEntry(ctypes.Structure):
    _fields_ = [("board", u8), ("reg", u8), ("raw", u32)]


class Sample(ctypes.Structure):
    _fields_ = [("board", u8), ("position", i16), ("force", i16), ("pwm", i16), ("setpoint", i16),
                ("mode", u8), ("status", u8), ("faults", u8)]  # fmt: skip


class Identity(ctypes.Structure):
    _fields_ = [("protocol_major", u8), ("protocol_minor", u8), ("device_kind", u8),
                ("firmware_major", u8), ("firmware_minor", u8), ("firmware_patch", u8),
                ("board_id", u32), ("capabilities", u16)]  # fmt: skip


class RegEntry(ctypes.Structure):
    _fields_ = [("minimum", u32), ("maximum", u32), ("default", u32), ("offset", u16), ("address", u8),
                ("type", u8), ("flags", u8), ("scale", u8)]  # fmt: skip


_MIRRORS: Final = {1: Event, 2: Frame, 3: RegVal, 4: SyncEntry, 5: Sample, 6: Identity, 7: RegEntry}
_P = ctypes.POINTER


def _declare(lib: ctypes.CDLL) -> None:
    sig = {
        "pn_host_sizeof": (ctypes.c_size_t, [ctypes.c_int]),
        "pn_host_reg_count": (u8, [u8]),
        "pn_host_reg_entry": (ctypes.c_int, [u8, u8, _P(RegEntry)]),
        "pn_host_wire_signed": (u8, [u8, u8]),
        "pn_host_scale": (None, [u8, u8, _P(u32), _P(u32)]),
        "pn_host_storage_size": (u16, [u8]),
        "pn_host_decode_all": (u32, [ctypes.c_void_p, ctypes.c_char_p, u32, _P(u32)]),
        "pn_crc16": (u16, [ctypes.c_char_p, u8]),
        "pn_crc_register": (u16, [ctypes.c_char_p, u8]),
        "pn_cobs_encode": (u8, [ctypes.c_char_p, u8, ctypes.c_char_p]),
        "pn_cobs_decode_in_place": (ctypes.c_int16, [ctypes.c_char_p, u8]),
        "pn_frame_error_name": (ctypes.c_char_p, [u8]),
        "pn_decoder_init": (None, [ctypes.c_void_p, u8]),
        "pn_decoder_reset": (None, [ctypes.c_void_p]),
        "pn_decoder_pending": (u8, [ctypes.c_void_p]),
        "pn_decoder_feed": (u16, [ctypes.c_void_p, ctypes.c_char_p, u16, _P(Event), _P(u8)]),
        "pn_frame_reg": (u8, [_P(Frame), u8]),
        "pn_frame_pair": (None, [_P(Frame), u8, _P(RegVal)]),
        "pn_frame_sync_entry": (None, [_P(Frame), u8, _P(SyncEntry)]),
        "pn_frame_sync_at_tick": (u32, [_P(Frame)]),
        "pn_frame_stream_period": (u16, [_P(Frame)]),
        "pn_frame_board": (u8, [_P(Frame), u8]),
        "pn_frame_tick": (u32, [_P(Frame)]),
        "pn_frame_sample": (None, [_P(Frame), u8, _P(Sample)]),
        "pn_frame_identity": (None, [_P(Frame), _P(Identity)]),
        "pn_frame_error": (None, [_P(Frame), _P(u8), _P(u8), _P(u8)]),
        "pn_encode_identify_request": (u8, [ctypes.c_char_p, u8, u8]),
        "pn_encode_identify_reply": (u8, [ctypes.c_char_p, u8, u8, _P(Identity)]),
        "pn_encode_read_request": (u8, [ctypes.c_char_p, u8, u8, ctypes.c_char_p, u8]),
        "pn_encode_pairs": (u8, [ctypes.c_char_p, u8, u8, u8, _P(RegVal), u8]),
        "pn_encode_write_reply": (u8, [ctypes.c_char_p, u8, u8, u32]),
        "pn_encode_error_reply": (u8, [ctypes.c_char_p, u8, u8, u8, u8, u8]),
        "pn_encode_sync_write": (u8, [ctypes.c_char_p, u8, u32, _P(SyncEntry), u8]),
        "pn_encode_stream_config": (u8, [ctypes.c_char_p, u8, u16, ctypes.c_char_p, u8]),
        "pn_encode_keepalive": (u8, [ctypes.c_char_p, u8, ctypes.c_char_p, u8]),
        "pn_encode_telemetry": (u8, [ctypes.c_char_p, u8, u32, _P(Sample), u8]),
    }
    for name, (restype, argtypes) in sig.items():
        fn = getattr(lib, name)
        fn.restype = restype
        fn.argtypes = argtypes


@lru_cache(maxsize=1)
def library() -> ctypes.CDLL:
    """The host build of the C firmware, compiled on first use (see ``emulator.cfirmware.build``)."""
    lib = ctypes.CDLL(str(build_shared_library()))
    _declare(lib)
    for which, mirror in _MIRRORS.items():
        size = lib.pn_host_sizeof(which)
        if size != ctypes.sizeof(mirror):
            raise RuntimeError(
                f"ctypes mirror {mirror.__name__} is {ctypes.sizeof(mirror)} bytes, C says {size}"
            )
    return lib


def _kind_byte(address: int) -> int:
    kind = device_kind_for_address(address)
    return _NO_KIND if kind is None else int(kind)


def _value(lib: ctypes.CDLL, address: int, reg: int, raw: int) -> int:
    if lib.pn_host_wire_signed(_kind_byte(address), reg) and raw & 0x8000_0000:
        return raw - (1 << 32)
    return raw


def kind_name(lib: ctypes.CDLL, kind: int) -> FrameErrorKind | str:
    """The Python FrameErrorKind of a C kind number (its plain name if Python has no such kind)."""
    name = lib.pn_frame_error_name(kind).decode()
    try:
        return FrameErrorKind(name)
    except ValueError:
        return name


def _message(lib: ctypes.CDLL, f: Frame) -> m.Message:
    t, a, s, n = f.type, f.address, f.seq, f.count
    ref = ctypes.byref(f)
    if t == MessageType.IDENTIFY_REQUEST:
        return m.IdentifyRequest(a, s)
    if t == MessageType.IDENTIFY_REPLY:
        ident = Identity()
        lib.pn_frame_identity(ref, ctypes.byref(ident))
        return m.IdentifyReply(a, s, *(getattr(ident, name) for name, _ in Identity._fields_))
    if t == MessageType.READ_REQUEST:
        return m.ReadRequest(a, s, tuple(lib.pn_frame_reg(ref, i) for i in range(n)))
    if t in (MessageType.READ_REPLY, MessageType.WRITE_REQUEST):
        pairs = []
        pair = RegVal()
        for i in range(n):
            lib.pn_frame_pair(ref, i, ctypes.byref(pair))
            pairs.append((pair.reg, _value(lib, a, pair.reg, pair.raw)))
        return (m.ReadReply if t == MessageType.READ_REPLY else m.WriteRequest)(a, s, pairs)
    if t == MessageType.WRITE_REPLY:
        return m.WriteReply(a, s, lib.pn_frame_tick(ref))
    if t == MessageType.ERROR_REPLY:
        code, reg, board = u8(), u8(), u8()
        lib.pn_frame_error(ref, ctypes.byref(code), ctypes.byref(reg), ctypes.byref(board))
        return m.ErrorReply(a, s, code.value, reg.value, board.value)
    if t == MessageType.SYNC_WRITE:
        entries = []
        entry = SyncEntry()
        for i in range(n):
            lib.pn_frame_sync_entry(ref, i, ctypes.byref(entry))
            entries.append((entry.board, entry.reg, _value(lib, entry.board, entry.reg, entry.raw)))
        return m.SyncWrite(a, s, lib.pn_frame_sync_at_tick(ref), entries)
    if t == MessageType.STREAM_CONFIG:
        boards = tuple(lib.pn_frame_board(ref, i) for i in range(n))
        return m.StreamConfig(a, s, lib.pn_frame_stream_period(ref), boards)
    if t == MessageType.TELEMETRY:
        samples = []
        sample = Sample()
        for i in range(n):
            lib.pn_frame_sample(ref, i, ctypes.byref(sample))
            samples.append(m.BoardSample(*(getattr(sample, name) for name, _ in Sample._fields_)))
        return m.Telemetry(a, s, lib.pn_frame_tick(ref), samples)
    if t == MessageType.KEEPALIVE:
        return m.KeepAlive(a, s, tuple(lib.pn_frame_board(ref, i) for i in range(n)))
    raise ValueError(f"the C decoder returned a message of type {t:#04x} this wrapper does not know")


class CDecoder:
    """protocol.codec.Decoder's interface on the C decoder: ``feed`` returns messages and FrameErrors.

    ``requests_only``: accept only request types (what a device does), as ``Decoder(accept=REQUEST_TYPES)``.
    Each FrameError's ``reply_code`` is the Python property; the C decoder's own choice is kept in
    ``c_reply_codes`` (one per FrameError, in order) for comparison.
    """

    def __init__(self, requests_only: bool = False) -> None:
        self._lib = lib = library()
        words = (lib.pn_host_sizeof(0) + 7) // 8
        self._state = (ctypes.c_uint64 * words)()
        lib.pn_decoder_init(self._state, ACCEPT_REQUESTS if requests_only else ACCEPT_ALL)
        self._event = Event()
        self._got = u8()
        self.c_reply_codes: list[int] = []

    @property
    def pending(self) -> int:
        """Bytes held of a frame not yet delimited."""
        return int(self._lib.pn_decoder_pending(self._state))

    def reset(self) -> None:
        """Drop any partial frame."""
        self._lib.pn_decoder_reset(self._state)

    def count(self, data: bytes) -> tuple[int, int]:
        """Decode ``data`` entirely in C: (events, intact messages); for throughput measurements."""
        messages = u32()
        events = self._lib.pn_host_decode_all(self._state, data, len(data), ctypes.byref(messages))
        return int(events), int(messages.value)

    def feed(self, data: bytes | bytearray | memoryview) -> list[m.Message | FrameError]:
        """Consume ``data``; the events of every frame it completes."""
        lib, ev, got = self._lib, self._event, self._got
        raw = bytes(data)
        events: list[m.Message | FrameError] = []
        at = 0
        while at < len(raw):
            chunk = raw[at : at + 0xFFFF]
            used = lib.pn_decoder_feed(self._state, chunk, len(chunk), ctypes.byref(ev), ctypes.byref(got))
            at += used
            if not got.value:
                continue
            if ev.kind == 0:
                events.append(_message(lib, ev.frame))
                continue
            f = ev.frame
            header = bool(ev.has_header)
            events.append(
                FrameError(
                    kind_name(lib, ev.kind),  # type: ignore[arg-type]
                    ev.size,
                    f.address if header else None,
                    f.seq if header else None,
                    f.type if header else None,
                )
            )
            self.c_reply_codes.append(ev.reply_code)
        return events


def _pairs(values: Sequence[tuple[int, int]]) -> ctypes.Array[RegVal]:
    return (RegVal * max(1, len(values)))(*(RegVal(reg, value & 0xFFFF_FFFF) for reg, value in values))


def encode(message: m.Message) -> bytes:
    """``message`` as wire bytes from the C encoder (COBS and delimiter included)."""
    lib = library()
    out = ctypes.create_string_buffer(MAX_WIRE)
    t, a, s = message.TYPE, message.address, message.seq
    if isinstance(message, m.IdentifyRequest):
        n = lib.pn_encode_identify_request(out, a, s)
    elif isinstance(message, m.IdentifyReply):
        ident = Identity(message.protocol_major, message.protocol_minor, message.device_kind,
                         message.firmware_major, message.firmware_minor, message.firmware_patch,
                         message.board_id, message.capabilities)  # fmt: skip
        n = lib.pn_encode_identify_reply(out, a, s, ctypes.byref(ident))
    elif isinstance(message, m.ReadRequest):
        n = lib.pn_encode_read_request(out, a, s, bytes(message.registers), len(message.registers))
    elif isinstance(message, m.ReadReply | m.WriteRequest):
        values = message.values if isinstance(message, m.ReadReply) else message.writes
        n = lib.pn_encode_pairs(out, a, int(t), s, _pairs(values), len(values))
    elif isinstance(message, m.WriteReply):
        n = lib.pn_encode_write_reply(out, a, s, message.tick)
    elif isinstance(message, m.ErrorReply):
        n = lib.pn_encode_error_reply(out, a, s, int(message.code), message.register, message.board)
    elif isinstance(message, m.SyncWrite):
        entries = (SyncEntry * len(message.writes))(
            *(SyncEntry(b, r, v & 0xFFFF_FFFF) for b, r, v in message.writes)
        )
        n = lib.pn_encode_sync_write(out, s, message.at_tick, entries, len(message.writes))
    elif isinstance(message, m.StreamConfig):
        boards = bytes(message.boards)
        n = lib.pn_encode_stream_config(out, s, message.period_ticks, boards, len(boards))
    elif isinstance(message, m.Telemetry):
        samples = (Sample * max(1, len(message.samples)))(*(Sample(*x) for x in message.samples))
        n = lib.pn_encode_telemetry(out, s, message.tick, samples, len(message.samples))
    elif isinstance(message, m.KeepAlive):
        boards = bytes(message.boards)
        n = lib.pn_encode_keepalive(out, s, boards, len(boards))
    else:
        raise TypeError(f"not a protocol message: {type(message).__name__}")
    if n == 0:
        raise ValueError(f"the C encoder refused {message!r}")
    return out.raw[:n]


def crc16(data: bytes) -> int:
    """The C CRC-16 of ``data`` (at most 255 bytes)."""
    return int(library().pn_crc16(data, len(data)))


def cobs_encode(data: bytes) -> bytes:
    """The C COBS encoding of ``data`` (fewer than 254 bytes)."""
    out = ctypes.create_string_buffer(len(data) + 2)
    n = library().pn_cobs_encode(data, len(data), out)
    return out.raw[:n]


def cobs_decode(encoded: bytes) -> bytes | None:
    """The C COBS decoding of ``encoded`` (no delimiter), or None if it is not valid COBS."""
    buf = ctypes.create_string_buffer(encoded, len(encoded))
    n = library().pn_cobs_decode_in_place(buf, len(encoded))
    return None if n < 0 else buf.raw[:n]
