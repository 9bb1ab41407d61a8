"""The hex test vectors: the encoder produces exactly these bytes and the decoder gives the messages back."""

from __future__ import annotations

import pytest

from protocol import cobs
from protocol.codec import Decoder, encode, encode_body
from protocol.constants import MessageType
from protocol.crc import crc16_bitwise
from protocol.vectors import VECTORS, TestVector


@pytest.mark.parametrize("vector", VECTORS, ids=[v.name for v in VECTORS])
def test_vector_encodes_to_its_bytes(vector: TestVector) -> None:
    assert encode(vector.message).hex() == vector.wire_hex


@pytest.mark.parametrize("vector", VECTORS, ids=[v.name for v in VECTORS])
def test_vector_decodes_to_its_message(vector: TestVector) -> None:
    assert Decoder().feed(vector.wire) == [vector.message]


@pytest.mark.parametrize("vector", VECTORS, ids=[v.name for v in VECTORS])
def test_vector_structure_by_hand(vector: TestVector) -> None:
    """Take the vector apart with the reference pieces: delimiter, COBS, header, bitwise CRC."""
    wire = vector.wire
    assert wire[-1] == 0 and 0 not in wire[:-1]
    body = cobs.decode(wire[:-1])
    assert body == encode_body(vector.message)
    address, message_type, seq, length = body[0], body[1], body[2], body[3]
    assert (address, message_type, seq) == (vector.message.address, vector.message.TYPE, vector.message.seq)
    assert length == len(body) - 6  # header of 4, CRC of 2
    assert int.from_bytes(body[-2:], "big") == crc16_bitwise(body[:-2])


def test_every_message_type_has_a_vector() -> None:
    assert {v.message.TYPE for v in VECTORS} == set(MessageType)


def test_write_request_vector_by_hand() -> None:
    """WriteRequest(0x10, seq 3, MODE=2, POSITION_SETPOINT=15000) laid out field by field."""
    body = bytes.fromhex("10 03 03 0a" + "10 00000002" + "13 00003a98")
    crc = crc16_bitwise(body).to_bytes(2, "big")
    vector = next(v for v in VECTORS if v.name == "WriteRequest")
    assert vector.wire == cobs.encode(body + crc) + b"\x00"
