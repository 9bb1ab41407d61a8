"""Protocol 1 framing, kept only so a host can recognise an old board and refuse it by name.

Protocol 1 frames had no length byte and a CRC-16/CCITT-FALSE (no final XOR) checked by a zero residue.
A protocol 2 device drops such frames at the CRC, and a protocol 1 device drops protocol 2 frames: neither
misreads the other. The host's handshake therefore asks in protocol 2 first and, if nothing answers, asks
again in protocol 1 with :func:`identify_request_v1`; an answer that :func:`decode_identify_reply_v1`
accepts is an old board, refused with ``IncompatibleVersion`` naming both versions.
"""

from __future__ import annotations

import binascii
import struct
from typing import Final

from protocol import cobs
from protocol.constants import FRAME_DELIMITER, IDENTIFY_REPLY_SIZE, MessageType
from protocol.messages import IdentifyReply

V1_CRC_INIT: Final = 0xFFFF
"""CRC-16/CCITT-FALSE initial value (no final XOR)."""
V1_HEADER_SIZE: Final = 3
"""Protocol 1 body header: address, type, seq."""
V1_CRC_SIZE: Final = 2
"""CRC-16 at the end of the body, big-endian."""
_IDENTIFY: Final = struct.Struct(">BBBBBBIH")


def _crc_ccitt_false(data: bytes) -> int:
    return binascii.crc_hqx(data, V1_CRC_INIT)


def identify_request_v1(address: int, seq: int) -> bytes:
    """The wire bytes of a protocol 1 IdentifyRequest (COBS + delimiter)."""
    body = bytes((address, int(MessageType.IDENTIFY_REQUEST), seq))
    body += _crc_ccitt_false(body).to_bytes(V1_CRC_SIZE, "big")
    return cobs.encode(body) + bytes((FRAME_DELIMITER,))


def decode_identify_reply_v1(encoded: bytes) -> IdentifyReply | None:
    """The IdentifyReply in a protocol 1 frame (``encoded``: the bytes before its delimiter), or None if the
    bytes are not one."""
    try:
        body = cobs.decode(encoded)
    except cobs.CobsDecodeError:
        return None
    if len(body) != V1_HEADER_SIZE + IDENTIFY_REPLY_SIZE + V1_CRC_SIZE or _crc_ccitt_false(body) != 0:
        return None
    address, message_type, seq = body[0], body[1], body[2]
    if message_type != MessageType.IDENTIFY_REPLY:
        return None
    try:
        return IdentifyReply(address, seq, *_IDENTIFY.unpack(body[V1_HEADER_SIZE:-V1_CRC_SIZE]))
    except ValueError:  # a field out of range: MessageError is a ValueError
        return None
