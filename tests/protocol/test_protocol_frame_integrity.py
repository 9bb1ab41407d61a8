"""Protocol 2 frame integrity: truncations and deletions never decode, and protocol 1 peers are told apart."""

from __future__ import annotations

import binascii
import struct

from hypothesis import given, settings
from protocol_strategies import messages

from protocol import cobs
from protocol.codec import Decoder, FrameError, FrameErrorKind, encode, encode_body
from protocol.constants import CRC_SIZE, DeviceKind, MessageType
from protocol.legacy import decode_identify_reply_v1, identify_request_v1
from protocol.messages import IdentifyReply, IdentifyRequest, Message, ReadRequest, StreamConfig


def _decoded_messages(wire: bytes) -> list[Message]:
    return [e for e in Decoder().feed(wire) if not isinstance(e, FrameError)]


@settings(max_examples=300, deadline=None)
@given(messages)
def test_no_truncation_or_single_deletion_of_a_frame_decodes(message: Message) -> None:
    wire = encode(message)
    frame = wire[:-1]
    for cut in range(1, len(frame)):
        assert _decoded_messages(frame[:cut] + b"\x00") == [], f"truncated to {cut} bytes"
    for at in range(len(frame)):
        damaged = frame[:at] + frame[at + 1 :] + b"\x00"
        assert _decoded_messages(damaged) == [], f"byte {at} deleted"


def _v1_body(address: int, message_type: int, seq: int, payload: bytes) -> bytes:
    """Protocol 1 body: no length byte, CRC-16/CCITT-FALSE without final XOR."""
    body = bytes((address, message_type, seq)) + payload
    return body + binascii.crc_hqx(body, 0xFFFF).to_bytes(CRC_SIZE, "big")


def _crc_low_byte_zero_read_request() -> tuple[ReadRequest, bytes]:
    """A ReadRequest whose protocol 1 CRC ends in 0x00 (the frames protocol 1 mis-accepted when cut)."""
    for seq in range(256):
        for register in range(256):
            body = _v1_body(0x10, MessageType.READ_REQUEST, seq, bytes((0x13, register)))
            if body[-1] == 0:
                return ReadRequest(0x10, seq, (0x13, register)), body
    raise AssertionError("no such request")


def test_the_protocol_1_truncation_hole_is_closed() -> None:
    request, v1_body = _crc_low_byte_zero_read_request()
    v1_wire = cobs.encode(v1_body)
    assert v1_wire[-1] == 0x01  # the trailing zero's code byte
    cut_v1 = cobs.decode(v1_wire[:-1])
    assert binascii.crc_hqx(cut_v1, 0xFFFF) == 0  # protocol 1 accepted the cut frame as a shorter read
    wire = encode(request)
    assert _decoded_messages(wire) == [request]
    assert _decoded_messages(wire[:-2] + b"\x00") == []


def test_a_length_byte_that_disagrees_with_the_body_is_refused_even_with_a_good_crc() -> None:
    body = bytearray(encode_body(StreamConfig(0x01, 2, 1, (0x10, 0x11)))[:-CRC_SIZE])
    body[3] += 1  # claims one payload byte more than it carries
    body += binascii.crc_hqx(bytes(body), 0xFFFF).__xor__(0xFFFF).to_bytes(CRC_SIZE, "big")
    (event,) = Decoder().feed(cobs.encode(bytes(body)) + b"\x00")
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.LENGTH_MISMATCH
    assert event.reply_code is None  # not trusted enough to answer


def test_protocol_1_and_2_frames_are_refused_by_the_other_side() -> None:
    (event,) = Decoder().feed(identify_request_v1(0x01, 7))
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.TOO_SHORT  # 5-byte v1 body
    v1_read = cobs.encode(_v1_body(0x10, MessageType.READ_REQUEST, 7, bytes((0x13, 0x34)))) + b"\x00"
    (event,) = Decoder().feed(v1_read)
    assert isinstance(event, FrameError) and event.kind is FrameErrorKind.BAD_CRC
    v2_body = cobs.decode(encode(IdentifyRequest(0x01, 7))[:-1])
    assert binascii.crc_hqx(v2_body, 0xFFFF) != 0  # a protocol 1 device drops it at its CRC check


def test_a_protocol_1_identify_reply_is_recognised() -> None:
    payload = struct.pack(">BBBBBBIH", 1, 3, int(DeviceKind.BRIDGE), 1, 0, 0, 0x5045_0001, 0x00E0)
    v1_frame = cobs.encode(_v1_body(0x01, MessageType.IDENTIFY_REPLY, 7, payload))
    reply = decode_identify_reply_v1(v1_frame)
    assert reply == IdentifyReply(0x01, 7, 1, 3, int(DeviceKind.BRIDGE), 1, 0, 0, 0x5045_0001, 0x00E0)
    assert reply.protocol_version == (1, 3)
    assert decode_identify_reply_v1(encode(reply)[:-1]) is None  # a protocol 2 frame is not a v1 one
    assert decode_identify_reply_v1(v1_frame[:-1]) is None
    assert (
        identify_request_v1(0x01, 7)
        == cobs.encode(_v1_body(0x01, MessageType.IDENTIFY_REQUEST, 7, b"")) + b"\x00"
    )
