"""A reference encoder of wire protocol 2 written from its specification, independent of the C code:
body = address, type, seq, payload length, payload, CRC-16/GENIBUS big-endian; wire = COBS(body) 0x00.
The payload layouts are the Python codec's (unchanged from protocol 1)."""

from __future__ import annotations

import binascii

from protocol import cobs, codec
from protocol.messages import Message

GENIBUS_INIT = 0xFFFF
GENIBUS_XOROUT = 0xFFFF
GENIBUS_RESIDUE = 0x1D0F


def genibus(data: bytes) -> int:
    """CRC-16/GENIBUS: poly 0x1021, init 0xFFFF, not reflected, xorout 0xFFFF."""
    return binascii.crc_hqx(data, GENIBUS_INIT) ^ GENIBUS_XOROUT


def body(address: int, message_type: int, seq: int, payload: bytes) -> bytes:
    head = bytes((address, message_type, seq, len(payload))) + payload
    return head + genibus(head).to_bytes(2, "big")


def wire(address: int, message_type: int, seq: int, payload: bytes) -> bytes:
    return cobs.encode(body(address, message_type, seq, payload)) + b"\x00"


def payload(message: Message) -> bytes:
    return codec._PACKERS[type(message)](message)


def encode(message: Message) -> bytes:
    return wire(message.address, int(message.TYPE), message.seq, payload(message))
