"""CRC-16/GENIBUS and COBS against published values and each other."""

from __future__ import annotations

from collections.abc import Callable

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import cobs
from protocol.constants import CRC_CHECK, CRC_RESIDUE
from protocol.crc import CRC_TABLE, crc16, crc16_bitwise, crc16_table, crc_register


@pytest.mark.parametrize("crc", [crc16, crc16_table, crc16_bitwise])
def test_crc_catalogue_check_value(crc: Callable[[bytes], int]) -> None:
    # reveng catalogue, CRC-16/GENIBUS: check=0xd64e, residue=0x1d0f over "123456789"
    assert crc(b"123456789") == CRC_CHECK == 0xD64E
    assert crc(b"") == 0x0000  # init 0xFFFF, final XOR 0xFFFF


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=300))
def test_crc_implementations_agree_and_the_residue_is_constant(data: bytes) -> None:
    value = crc16(data)
    assert value == crc16_table(data) == crc16_bitwise(data)
    assert crc_register(data + value.to_bytes(2, "big")) == CRC_RESIDUE == 0x1D0F


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=1, max_size=60))
def test_a_trailing_zero_changes_the_residue(data: bytes) -> None:
    """Without a final XOR an intact body plus a zero byte kept residue 0 (the protocol 1 truncation hole)."""
    body = data + crc16(data).to_bytes(2, "big")
    assert crc_register(body + b"\x00") != CRC_RESIDUE


def test_crc_table_first_entries() -> None:
    assert CRC_TABLE[0] == 0 and CRC_TABLE[1] == 0x1021 and CRC_TABLE[255] == 0x1EF0


# Wikipedia "Consistent Overhead Byte Stuffing", encoding examples 1-11 (without the delimiter).
WIKIPEDIA = [
    ("00", "0101"),
    ("0000", "010101"),
    ("00110000", "0102110101"),
    ("11220033", "0311220233"),
    ("11223344", "0511223344"),
    ("11000000", "0211010101"),
    (bytes(range(1, 255)).hex(), "ff" + bytes(range(1, 255)).hex()),
    (bytes(range(0, 255)).hex(), "01ff" + bytes(range(1, 255)).hex()),
    (bytes(range(1, 256)).hex(), "ff" + bytes(range(1, 255)).hex() + "02ff"),
    (bytes(range(2, 256)).hex() + "00", "ff" + bytes(range(2, 256)).hex() + "0101"),
    (bytes(range(3, 256)).hex() + "0001", "fe" + bytes(range(3, 256)).hex() + "0201"),
]


@pytest.mark.parametrize(("plain", "encoded"), WIKIPEDIA)
def test_cobs_published_examples(plain: str, encoded: str) -> None:
    assert cobs.encode(bytes.fromhex(plain)).hex() == encoded
    assert cobs.decode(bytes.fromhex(encoded)).hex() == plain


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=800))
def test_cobs_round_trip_has_no_zero_and_bounded_overhead(data: bytes) -> None:
    encoded = cobs.encode(data)
    assert 0 not in encoded
    assert len(encoded) <= len(data) + len(data) // 254 + 1
    assert cobs.decode(encoded) == data


@pytest.mark.parametrize("bad", ["00", "0511", "021100", "03110022"])
def test_cobs_rejects_invalid_input(bad: str) -> None:
    with pytest.raises(cobs.CobsDecodeError):
        cobs.decode(bytes.fromhex(bad))
