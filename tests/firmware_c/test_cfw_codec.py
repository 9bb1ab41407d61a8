"""The C codec (firmware/src/pn_codec.c, pn_decoder.c) against wire protocol 2 and the Python codec."""

from __future__ import annotations

import binascii
from pathlib import Path

import pytest
from cfw_strategies import messages
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.cfirmware import codec
from protocol import cobs
from protocol.codec import Decoder, FrameError, FrameErrorKind, encode, encode_frame, frame_body
from protocol.constants import CRC_RESIDUE, REQUEST_TYPES, ErrorCode, MessageType
from protocol.crc import crc16
from protocol.messages import ErrorReply, IdentifyRequest, ReadRequest, SyncWrite, WriteRequest
from protocol.vectors import VECTORS

MAX_WIRE = 64
MAX_ENCODED = 63


def test_crc_is_genibus_check_value_and_residue() -> None:
    assert codec.crc16(b"123456789") == 0xD64E
    body = frame_body(0x10, 0x01, 7, b"")
    assert codec.library().pn_crc_register(body, len(body)) == CRC_RESIDUE


@given(st.binary(max_size=255))
def test_crc_equals_the_reference_for_any_bytes(data: bytes) -> None:
    assert codec.crc16(data) == binascii.crc_hqx(data, 0xFFFF) ^ 0xFFFF


@given(st.binary(max_size=253))
def test_cobs_equals_the_python_cobs_and_round_trips(data: bytes) -> None:
    encoded = codec.cobs_encode(data)
    assert encoded == cobs.encode(data)
    assert 0 not in encoded
    assert codec.cobs_decode(encoded) == data


@given(st.binary(min_size=1, max_size=MAX_ENCODED).filter(lambda b: 0 not in b))
def test_cobs_decode_refuses_exactly_what_python_refuses(encoded: bytes) -> None:
    try:
        expected: bytes | None = cobs.decode(encoded)
    except cobs.CobsDecodeError:
        expected = None
    assert codec.cobs_decode(encoded) == expected


@settings(max_examples=400)
@given(messages)
def test_c_encoder_gives_the_python_encoders_bytes(message: object) -> None:
    assert codec.encode(message) == encode(message)  # type: ignore[arg-type]


@settings(max_examples=400)
@given(messages)
def test_c_decoder_gives_back_every_message(message: object) -> None:
    wire = encode(message)  # type: ignore[arg-type]
    assert len(wire) <= MAX_WIRE
    assert codec.CDecoder().feed(wire) == [message]


@settings(max_examples=150)
@given(st.lists(messages, min_size=1, max_size=6), st.data())
def test_any_chunking_gives_the_same_events(batch: list[object], data: st.DataObject) -> None:
    stream = b"".join(encode(msg) for msg in batch)  # type: ignore[arg-type]
    cuts = sorted(data.draw(st.lists(st.integers(0, len(stream)), max_size=12)))
    decoder = codec.CDecoder()
    events = []
    start = 0
    for cut in [*cuts, len(stream)]:
        events += decoder.feed(stream[start:cut])
        start = cut
    assert events == batch
    assert decoder.pending == 0


def _one(data: bytes, requests_only: bool = False) -> tuple[FrameError, int]:
    decoder = codec.CDecoder(requests_only)
    events = decoder.feed(data)
    assert len(events) == 1
    assert isinstance(events[0], FrameError)
    return events[0], decoder.c_reply_codes[0]


def test_a_lone_delimiter_is_no_frame_and_a_partial_frame_is_held() -> None:
    decoder = codec.CDecoder()
    assert decoder.feed(b"\x00\x00") == []
    wire = encode(IdentifyRequest(0x10, 1))
    assert decoder.feed(wire[:-1]) == []
    assert decoder.pending == len(wire) - 1
    assert decoder.feed(b"\x00") == [IdentifyRequest(0x10, 1)]


def test_oversize_run_is_reported_once_with_its_size_then_resynchronised() -> None:
    good = encode(IdentifyRequest(0x10, 1))
    run = b"\x01" * 200
    decoder = codec.CDecoder()
    events = decoder.feed(run + b"\x00" + good)
    assert events[0] == FrameError(FrameErrorKind.OVERSIZE, 201)
    assert events[1:] == [IdentifyRequest(0x10, 1)]
    assert decoder.pending == 0


def test_sixty_three_bytes_are_held_and_sixty_four_are_oversize() -> None:
    held, _ = _one(b"\x01" * MAX_ENCODED + b"\x00")
    assert held.kind != FrameErrorKind.OVERSIZE
    over, _ = _one(b"\x01" * (MAX_ENCODED + 1) + b"\x00")
    assert (over.kind, over.size) == (FrameErrorKind.OVERSIZE, MAX_ENCODED + 2)


def test_frame_error_kinds_and_the_reply_codes_the_device_answers() -> None:
    good = frame_body(0x10, MessageType.READ_REQUEST, 9, b"\x10")
    cases = {
        "too_short": (cobs.encode(good[:5]) + b"\x00", None),
        "bad_crc": (cobs.encode(good[:-1] + bytes([good[-1] ^ 1])) + b"\x00", None),
        "cobs_error": (b"\x05\x01\x00", None),
        "unknown_message": (encode_frame(0x10, 0x7F, 9, b""), ErrorCode.UNKNOWN_MESSAGE),
        "bad_payload_length": (encode_frame(0x10, MessageType.READ_REQUEST, 9, b""), ErrorCode.BAD_LENGTH),
        "bad_address": (encode_frame(0x00, MessageType.READ_REQUEST, 9, b"\x10"), ErrorCode.BAD_ADDRESS),
        "bad_field": (encode_frame(0x10, MessageType.ERROR_REPLY, 9, b"\x00\xff\x10"), ErrorCode.BAD_VALUE),
    }
    for kind, (wire, reply) in cases.items():
        error, c_reply = _one(wire)
        assert error.kind == kind, kind
        assert error.size == len(wire)
        assert error.reply_code == reply, kind
        assert c_reply == (0 if reply is None else int(reply)), kind
    # An address a reply can carry gets BAD_ADDRESS; a reserved one gets nothing.
    error, c_reply = _one(encode_frame(0x01, MessageType.SYNC_WRITE, 3, bytes(10)))
    assert (error.kind, error.address, error.seq, c_reply) == ("bad_address", 0x01, 3, ErrorCode.BAD_ADDRESS)
    error, c_reply = _one(encode_frame(0x7F, MessageType.IDENTIFY_REQUEST, 3, b""))
    assert (error.kind, c_reply) == ("bad_address", 0)


def test_length_byte_that_disagrees_with_the_body_is_refused() -> None:
    head = bytes((0x10, MessageType.READ_REQUEST, 4, 2, 0x10))  # claims 2 payload bytes, carries 1
    wire = cobs.encode(head + crc16(head).to_bytes(2, "big")) + b"\x00"
    error, c_reply = _one(wire)
    assert (error.kind, error.address, c_reply) == ("length_mismatch", None, 0)


def test_a_truncated_frame_never_decodes() -> None:
    wire = encode(WriteRequest(0x10, 3, ((0x10, 2), (0x13, 15_000))))
    for cut in range(1, len(wire) - 1):
        damaged = wire[:cut] + b"\x00"
        events = codec.CDecoder().feed(damaged)
        assert len(events) == 1 and isinstance(events[0], FrameError), cut


def test_requests_only_decoder_refuses_replies_as_unknown_message() -> None:
    wire = encode(ErrorReply(0x10, 2, ErrorCode.BUSY))
    error, c_reply = _one(wire, requests_only=True)
    assert (error.kind, error.message_type, c_reply) == ("unknown_message", 0x8E, ErrorCode.UNKNOWN_MESSAGE)
    assert codec.CDecoder().feed(wire) == [ErrorReply(0x10, 2, ErrorCode.BUSY)]


@pytest.mark.parametrize(
    "message",
    [
        ReadRequest(0x10, 1, tuple(range(11))),
        SyncWrite(0x00, 5, 500, [(0x10 + i, 0x13, -i) for i in range(8)]),
    ],
)
def test_c_encoder_refuses_nothing_the_protocol_allows(message: object) -> None:
    assert codec.CDecoder().feed(codec.encode(message)) == [message]  # type: ignore[arg-type]


def test_the_c_frame_error_kinds_are_the_python_ones_in_their_order() -> None:
    lib = codec.library()
    kinds = list(FrameErrorKind)
    c_kinds = [lib.pn_frame_error_name(i).decode() for i in range(len(kinds) + 2)]
    assert c_kinds == ["ok", *(kind.value for kind in kinds), "?"]


DOCS = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"


def test_the_docs_hex_vectors_decode_in_c_and_re_encode_to_the_same_bytes() -> None:
    wires = [
        bytes.fromhex(line.split(":", 1)[1])
        for line in DOCS.read_text().splitlines()
        if line.startswith("wire: ") and "COBS" not in line
    ]
    assert len(wires) == len(VECTORS)
    for wire, vector in zip(wires, VECTORS, strict=True):
        assert codec.CDecoder().feed(wire) == [vector.message], vector.name
        assert codec.encode(vector.message) == wire, vector.name


def _frames_and_garbage() -> st.SearchStrategy[bytes]:
    """Byte streams a link produces: valid frames, damaged frames, garbage runs, stray delimiters."""
    frame = messages.map(encode)

    @st.composite
    def damaged(draw: st.DrawFn) -> bytes:
        wire = bytearray(draw(frame))
        for _ in range(draw(st.integers(1, 3))):
            action = draw(st.sampled_from(["flip", "drop", "insert", "cut"]))
            at = draw(st.integers(0, len(wire) - 1))
            if action == "flip":
                wire[at] ^= 1 << draw(st.integers(0, 7))
            elif action == "drop" and len(wire) > 1:
                del wire[at]
            elif action == "insert":
                wire.insert(at, draw(st.integers(0, 255)))
            else:
                wire = wire[:at] + b"\x00"
        return bytes(wire)

    intact_odd = st.builds(
        encode_frame,
        st.sampled_from([0x00, 0x01, 0x10, 0x7E, 0x7F, 0x05]),
        st.sampled_from([*range(0x01, 0x08), 0x81, 0x82, 0x83, 0x8E, 0x90, 0x42]),
        st.integers(0, 255),
        st.binary(max_size=20),
    )
    piece = st.one_of(frame, damaged(), intact_odd, st.binary(max_size=90), st.just(b"\x00"))
    return st.lists(piece, max_size=8).map(b"".join)


@settings(max_examples=300)
@given(_frames_and_garbage(), st.booleans())
def test_c_decoder_gives_the_python_decoders_events(stream: bytes, requests_only: bool) -> None:
    python = Decoder(accept=REQUEST_TYPES if requests_only else None)
    c = codec.CDecoder(requests_only)
    expected = python.feed(stream)
    got = c.feed(stream)
    assert len(got) == len(expected)
    c_errors = iter(c.c_reply_codes)
    for mine, theirs in zip(got, expected, strict=True):
        if isinstance(theirs, FrameError):
            assert isinstance(mine, FrameError), (mine, theirs)
            assert (mine.kind, mine.size, mine.address, mine.seq, mine.message_type) == (
                theirs.kind, theirs.size, theirs.address, theirs.seq, theirs.message_type)  # fmt: skip
            assert next(c_errors) == (theirs.reply_code or 0)
        else:
            assert mine == theirs
    assert c.pending == python.pending
