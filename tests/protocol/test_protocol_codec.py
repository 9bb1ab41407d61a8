"""The codec: round trips, never raising, resynchronisation, each error kind, counters."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from protocol_strategies import messages

from protocol import cobs
from protocol.codec import Decoder, FrameError, FrameErrorKind, decode_body, encode, encode_body, encode_frame
from protocol.constants import (
    CRC_RESIDUE,
    MAX_ENCODED_FRAME,
    MAX_WIRE_FRAME,
    MAX_WRITE_REGISTERS,
    REQUEST_TYPES,
    ErrorCode,
    MessageType,
)
from protocol.crc import crc_register
from protocol.errors import EncodeError, MessageError
from protocol.messages import (
    BoardSample,
    ErrorReply,
    IdentifyRequest,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncWrite,
    Telemetry,
    WriteRequest,
)

PROPERTY = settings(max_examples=300, deadline=None)


def feed_in_chunks(decoder: Decoder, data: bytes, sizes: list[int]) -> list[object]:
    events: list[object] = []
    at = 0
    for size in sizes:
        events += decoder.feed(data[at : at + size])
        at += size
    events += decoder.feed(data[at:])
    return events


@PROPERTY
@given(messages)
def test_every_message_round_trips_within_the_frame_limit(message: object) -> None:
    wire = encode(message)  # type: ignore[arg-type]
    assert len(wire) <= MAX_WIRE_FRAME
    assert wire[-1] == 0 and 0 not in wire[:-1]
    decoder = Decoder()
    assert decoder.feed(wire) == [message]
    assert decoder.frames_ok == 1 and decoder.stats.total_errors == 0


@PROPERTY
@given(st.lists(messages, min_size=1, max_size=6), st.lists(st.integers(0, 70), max_size=40))
def test_a_stream_of_messages_decodes_identically_in_any_chunking(
    msgs: list[object], sizes: list[int]
) -> None:
    stream = b"".join(encode(m) for m in msgs)  # type: ignore[arg-type]
    assert feed_in_chunks(Decoder(), stream, sizes) == msgs


@PROPERTY
@given(st.binary(max_size=700), st.lists(st.integers(0, 80), max_size=30))
def test_any_bytes_in_any_chunking_never_raise_and_give_the_same_events(
    data: bytes, sizes: list[int]
) -> None:
    whole = Decoder()
    expected = whole.feed(data)
    chunked = Decoder()
    events = feed_in_chunks(chunked, data, sizes)
    assert events == expected
    assert chunked.pending <= MAX_ENCODED_FRAME
    assert chunked.stats == whole.stats
    for event in events:
        if isinstance(event, FrameError):
            assert isinstance(event.kind, FrameErrorKind) and event.size >= 2
    # every byte is accounted for: frames' sizes + ignored lone delimiters + the undelimited tail
    consumed = sum(e.size if isinstance(e, FrameError) else len(encode(e)) for e in events)  # type: ignore[arg-type]
    lone = sum(1 for i, b in enumerate(data) if b == 0 and (i == 0 or data[i - 1] == 0))
    tail = len(data) - (data.rfind(0) + 1)
    assert consumed + lone + tail == len(data)


@PROPERTY
@given(st.binary(max_size=300), messages, messages)
def test_after_garbage_the_next_frame_after_a_delimiter_is_decoded(
    garbage: bytes, first: object, second: object
) -> None:
    decoder = Decoder()
    events = decoder.feed(garbage + b"\x00" + encode(first))  # type: ignore[arg-type]
    assert events[-1] == first
    # without a delimiter after the garbage, the first frame may be lost but the next one is not
    decoder = Decoder()
    events = decoder.feed(garbage) + decoder.feed(encode(first) + encode(second))  # type: ignore[arg-type]
    assert events[-1] == second


def _corrupted(message: object, index: int) -> bytes:
    body = bytearray(encode_body(message))  # type: ignore[arg-type]
    body[index] ^= 0x01
    return cobs.encode(bytes(body)) + b"\x00"


def test_bad_crc_is_reported_with_its_size_and_counted() -> None:
    message = WriteRequest(0x10, 7, [(0x13, 12_000)])
    wire = _corrupted(message, 4)
    decoder = Decoder()
    (event,) = decoder.feed(wire)
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.BAD_CRC
    assert event.size == len(wire) and event.address is None and event.reply_code is None
    assert decoder.crc_errors == 1 and decoder.framing_errors == 0
    assert decoder.feed(encode(message)) == [message]  # in sync at once


def test_cobs_error_when_a_code_points_past_the_end() -> None:
    (event,) = Decoder().feed(b"\x09\x10\x01\x00")
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.COBS_ERROR and event.size == 4


def test_truncated_frame_is_too_short() -> None:
    (event,) = Decoder().feed(cobs.encode(b"\x10\x01\x02\x03") + b"\x00")
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.TOO_SHORT


def test_a_frame_cut_short_by_line_noise_is_dropped_and_the_next_one_decoded() -> None:
    message = ReadRequest(0x10, 1, [0x10, 0x13, 0x34])
    wire = encode(message)
    decoder = Decoder()
    events = decoder.feed(wire[:5] + b"\x00" + wire)
    assert isinstance(events[0], FrameError) and events[0].kind in (
        FrameErrorKind.COBS_ERROR,
        FrameErrorKind.BAD_CRC,
    )
    assert events[1:] == [message]


def test_oversize_runs_are_discarded_without_buffering_and_reported_once() -> None:
    decoder = Decoder()
    for _ in range(50):
        assert decoder.feed(b"\x55" * 40) == []
        assert decoder.pending <= MAX_ENCODED_FRAME
    message = IdentifyRequest(0x10, 3)
    events = decoder.feed(b"\x00" + encode(message))
    assert len(events) == 2
    assert isinstance(events[0], FrameError) and events[0].kind is FrameErrorKind.OVERSIZE
    assert events[0].size == 50 * 40 + 1
    assert events[1] == message
    assert decoder.stats.errors[FrameErrorKind.OVERSIZE] == 1


def test_a_64_byte_frame_is_accepted_and_65_is_oversize() -> None:
    largest = Telemetry(0x01, 0, 0xFFFF_FFFF, [BoardSample(0x10, -1, -1, -1, -1, 255, 255, 255)] * 4)
    assert len(encode(largest)) <= MAX_WIRE_FRAME
    stuffed = b"\x01" * (MAX_ENCODED_FRAME + 1) + b"\x00"
    (event,) = Decoder().feed(stuffed)
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.OVERSIZE


def test_lone_delimiters_are_ignored() -> None:
    decoder = Decoder()
    assert decoder.feed(b"\x00\x00\x00") == []
    assert decoder.stats.total_errors == 0


def test_unknown_message_type_keeps_the_header_so_a_device_can_answer() -> None:
    (event,) = Decoder().feed(encode_frame(0x10, 0x7F, 42, b"\x01"))
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.UNKNOWN_MESSAGE
    assert (event.address, event.seq, event.message_type) == (0x10, 42, 0x7F)
    assert event.reply_code is ErrorCode.UNKNOWN_MESSAGE


def test_accept_filter_turns_reply_types_into_unknown_messages_on_a_device() -> None:
    decoder = Decoder(accept=REQUEST_TYPES)
    telemetry = Telemetry(0x01, 0, 0, [])
    (event,) = decoder.feed(encode(telemetry))
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.UNKNOWN_MESSAGE
    request = IdentifyRequest(0x10, 1)
    assert decoder.feed(encode(request)) == [request]


@pytest.mark.parametrize(
    ("message_type", "payload"),
    [
        (MessageType.READ_REQUEST, b""),  # no register
        (MessageType.READ_REQUEST, bytes(range(12))),  # one more than fits a reply
        (MessageType.WRITE_REQUEST, b"\x13\x00\x00\x01"),  # a value cut short
        (MessageType.WRITE_REQUEST, b""),
        (MessageType.IDENTIFY_REQUEST, b"\x00"),
        (MessageType.WRITE_REPLY, b"\x00\x00\x01"),
        (MessageType.TELEMETRY, b"\x00\x00\x00\x01" + b"\x10" * 11),
    ],
)
def test_bad_payload_length_is_answerable_with_bad_length(message_type: int, payload: bytes) -> None:
    (event,) = Decoder().feed(encode_frame(0x10 if message_type != MessageType.TELEMETRY else 0x01,
                                           message_type, 9, payload))  # fmt: skip
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.BAD_PAYLOAD_LENGTH
    assert event.reply_code is ErrorCode.BAD_LENGTH and event.seq == 9


def test_bad_address_for_the_message_type() -> None:
    (event,) = Decoder().feed(encode_frame(0x00, MessageType.READ_REQUEST, 1, b"\x10"))
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.BAD_ADDRESS
    assert event.reply_code is ErrorCode.BAD_ADDRESS
    (event,) = Decoder().feed(
        encode_frame(0x05, MessageType.READ_REQUEST, 1, b"\x10")
    )  # reserved I2C address
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.BAD_ADDRESS
    assert event.reply_code is None  # no valid address to answer from


def test_bad_field_for_an_error_code_zero() -> None:
    (event,) = Decoder().feed(encode_frame(0x10, MessageType.ERROR_REPLY, 1, b"\x00\xff\x10"))
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.BAD_FIELD


def test_decode_body_never_raises_on_short_or_corrupt_bodies() -> None:
    for body in (b"", b"\x10", b"\x10\x02\x01\x10", b"\xff" * 62):
        assert isinstance(decode_body(body), FrameError)
    body = encode_body(ReadRequest(0x10, 1, [0x10]))
    assert decode_body(body) == ReadRequest(0x10, 1, (0x10,))
    assert crc_register(body) == CRC_RESIDUE  # the residue over an intact body


def test_u32_registers_travel_unsigned_and_others_signed() -> None:
    reply = ReadReply(0x01, 1, [(0x05, 0xFFFF_FFF0)])  # bridge TICK is u32
    assert Decoder().feed(encode(reply)) == [reply]
    with pytest.raises(MessageError, match=r"values\[0\]\.value"):
        ReadReply(0x01, 1, [(0x05, -1)])
    with pytest.raises(MessageError, match=r"writes\[0\]\.value"):
        WriteRequest(0x10, 1, [(0x14, 2**31)])  # FORCE_SETPOINT is i16: wire form i32


def test_invalid_messages_name_the_field() -> None:
    with pytest.raises(MessageError, match=r"WriteRequest\.writes: 12 items"):
        WriteRequest(0x10, 1, [(0x10 + i, 0) for i in range(MAX_WRITE_REGISTERS + 1)])
    with pytest.raises(MessageError, match=r"ReadRequest\.seq: 256"):
        ReadRequest(0x10, 256, [1])
    with pytest.raises(MessageError, match=r"SyncWrite\.address: must be 0x00"):
        SyncWrite(0x10, 1, 0, [(0x10, 0x13, 1)])
    with pytest.raises(MessageError, match=r"StreamConfig\.address"):
        StreamConfig(0x10, 1, 1, [0x10])
    with pytest.raises(MessageError, match=r"BoardSample\.pwm"):
        BoardSample(0x10, 0, 0, 40_000, 0, 0, 0, 0)
    with pytest.raises(MessageError, match=r"IdentifyRequest\.address: 0x7f"):
        IdentifyRequest(0x7F, 0)
    with pytest.raises(MessageError, match="must be an int"):
        ReadRequest(0x10, 1, ["MODE"])  # type: ignore[list-item]
    with pytest.raises(EncodeError, match="not a protocol message"):
        encode(object())  # type: ignore[arg-type]


def test_error_reply_board_defaults_to_its_address_and_codes_become_enums() -> None:
    reply = ErrorReply(0x10, 1, 3, 0x13)
    assert reply.board == 0x10 and reply.code is ErrorCode.OUT_OF_RANGE
    (decoded,) = Decoder().feed(encode(reply))
    assert decoded == reply
    future = ErrorReply(0x10, 1, 200)  # a code from a newer minor version stays an int
    assert Decoder().feed(encode(future)) == [future]


def test_counters_split_crc_and_framing_errors() -> None:
    decoder = Decoder()
    good = encode(IdentifyRequest(0x10, 1))
    stream = (
        good + _corrupted(IdentifyRequest(0x10, 2), 1) + b"\x03\x01\x00" + encode_frame(0x10, 0x70, 1, b"")
    )
    decoder.feed(stream)
    assert decoder.frames_ok == 1
    assert decoder.crc_errors == 1
    assert decoder.framing_errors == 2
    unknown = encode_frame(0x10, 0x70, 1, b"")
    assert decoder.stats.bytes_in == len(good) + len(_corrupted(IdentifyRequest(0x10, 2), 1)) + 3 + len(
        unknown
    )


def test_one_huge_chunk_of_garbage_is_counted_not_buffered() -> None:
    decoder = Decoder()
    assert decoder.feed(b"\x07" * 10_000) == []
    assert decoder.pending == 0
    message = IdentifyRequest(0x10, 4)
    events = decoder.feed(b"\x07" * 100 + b"\x00" + encode(message))
    assert isinstance(events[0], FrameError) and events[0].kind is FrameErrorKind.OVERSIZE
    assert events[0].size == 10_101 and events[1:] == [message]
