"""CRC-16/GENIBUS: poly 0x1021, init 0xFFFF, not reflected, final XOR 0xFFFF; check("123456789") = 0xD64E.

Three implementations of the same function: ``crc16`` (the C-speed stdlib ``binascii.crc_hqx``, used by the
codec), ``crc16_table`` (256-entry table, as a firmware with flash to spare would do) and ``crc16_bitwise``
(no table, as in the generated C header). Tests check all three agree. ``crc_register`` is the register
before the final XOR: over an intact body including its CRC it equals ``CRC_RESIDUE`` (one call checks a
frame).
"""

from __future__ import annotations

import binascii
from typing import Final

from protocol.constants import CRC_INIT, CRC_POLY, CRC_XOROUT

_MASK: Final = 0xFFFF
_TOP_BIT: Final = 0x8000


def crc16(data: bytes | bytearray | memoryview) -> int:
    """CRC-16/GENIBUS of ``data``: the value sent (big-endian) after a frame's header and payload."""
    return binascii.crc_hqx(data, CRC_INIT) ^ CRC_XOROUT


def crc_register(data: bytes | bytearray | memoryview) -> int:
    """The CRC register after ``data`` from CRC_INIT, without the final XOR (``CRC_RESIDUE`` for a body
    that ends in its own intact CRC)."""
    return binascii.crc_hqx(data, CRC_INIT)


def crc16_bitwise(data: bytes | bytearray | memoryview) -> int:
    """The same CRC, bit by bit (the C header's variant)."""
    crc = CRC_INIT
    for byte in bytes(data):
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) if crc & _TOP_BIT else (crc << 1)
            crc &= _MASK
    return crc ^ CRC_XOROUT


def _make_table() -> tuple[int, ...]:
    table = []
    for index in range(256):
        crc = index << 8
        for _ in range(8):
            crc = ((crc << 1) ^ CRC_POLY) if crc & _TOP_BIT else (crc << 1)
            crc &= _MASK
        table.append(crc)
    return tuple(table)


CRC_TABLE: Final = _make_table()
"""crc16 of each single byte value starting from 0 (table-driven variant)."""


def crc16_table(data: bytes | bytearray | memoryview) -> int:
    """The same CRC with a 256-entry table, one lookup per byte."""
    crc = CRC_INIT
    table = CRC_TABLE
    for byte in bytes(data):
        crc = ((crc << 8) & _MASK) ^ table[((crc >> 8) ^ byte) & 0xFF]
    return crc ^ CRC_XOROUT
