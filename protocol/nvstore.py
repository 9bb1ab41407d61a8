"""The actuator board's non-volatile store: which registers it keeps, and the bytes of its image.

A board keeps its configuration (the registers marked ``persistent`` in ``protocol.register_map``:
calibration, gain banks, control law, limits) in non-volatile memory (EEPROM on an AVR, flash on a
Cortex-M0+, memory or a file in the emulator). NV_COMMAND SAVE writes the image; every reset and power-up
restores it (NV_STATUS says whether it did); ERASE empties the store, so the firmware's defaults hold until
the next SAVE. Both firmwares write and read the same image, byte for byte, so a file an emulator wrote
carries over to the other firmware:

    offset  size  field
    0       2     magic "PN"
    2       2     layout id (u16, little-endian): the CRC below of (address, type code) of each persistent
                  register in address order, so that an image written for another register table is refused
    4       4     saves (u32, little-endian): SAVEs taken so far (the memory's wear count; NV_SAVES)
    8       n     each persistent register's raw value at its declared width, little-endian, address order
    8 + n   2     CRC-16/GENIBUS (the frame CRC, ``protocol.crc``) of bytes 0 .. 8 + n - 1, little-endian

An image is refused whole (nothing of it is loaded) for a bad magic, layout id or CRC, or a value outside
its register's range; a store that is erased (all 0xFF, as erased EEPROM reads) or empty is blank.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Final

from protocol.constants import REG_TYPE_BITS, SIGNED_REG_TYPES, DeviceKind, RegType
from protocol.crc import crc16
from protocol.register_map import REGISTER_TABLES
from protocol.register_model import Register

NV_MAGIC: Final = b"PN"
NV_HEADER_SIZE: Final = 8
NV_CRC_SIZE: Final = 2
NV_ERASED_BYTE: Final = 0xFF
TYPE_CODES: Final[dict[RegType, int]] = {reg_type: index for index, reg_type in enumerate(RegType)}
"""The storage type codes (the C tables' PN_TYPE_*)."""

PERSISTENT_REGISTERS: Final[tuple[Register, ...]] = tuple(
    sorted((r for r in REGISTER_TABLES[DeviceKind.ACTUATOR] if r.persistent), key=lambda r: r.address)
)
"""The registers the store keeps, in address order (the order of the image)."""


def _width(reg: Register) -> int:
    return REG_TYPE_BITS[reg.type] // 8


NV_VALUES_SIZE: Final = sum(_width(r) for r in PERSISTENT_REGISTERS)
NV_IMAGE_SIZE: Final = NV_HEADER_SIZE + NV_VALUES_SIZE + NV_CRC_SIZE
"""Bytes of an image: what the board's non-volatile memory must hold."""
NV_LAYOUT_ID: Final = crc16(bytes(b for r in PERSISTENT_REGISTERS for b in (r.address, TYPE_CODES[r.type])))


class NvImageError(ValueError):
    """An image the board refuses (the reason says why)."""


@dataclass(frozen=True, slots=True)
class NvImage:
    """A decoded image: each persistent register's raw value (by address) and the saves count."""

    values: dict[int, int]
    saves: int


def pack_image(values: Mapping[int, int], saves: int) -> bytes:
    """The image of ``values`` (raw, by address; every persistent register) after ``saves`` saves."""
    out = bytearray(NV_MAGIC)
    out += NV_LAYOUT_ID.to_bytes(2, "little")
    out += (saves & 0xFFFF_FFFF).to_bytes(4, "little")
    for reg in PERSISTENT_REGISTERS:
        raw = values[reg.address]
        if not reg.minimum <= raw <= reg.maximum:
            raise ValueError(f"{reg.name}: raw value {raw} outside [{reg.minimum}, {reg.maximum}]")
        out += (raw & ((1 << (8 * _width(reg))) - 1)).to_bytes(_width(reg), "little")
    out += crc16(out).to_bytes(2, "little")
    return bytes(out)


def is_blank(data: bytes) -> bool:
    """True for a store that holds no image: empty, or erased (every byte 0xFF)."""
    return all(b == NV_ERASED_BYTE for b in data[:NV_IMAGE_SIZE])


def unpack_image(data: bytes) -> NvImage:
    """Decode an image (the first NV_IMAGE_SIZE bytes of ``data``); NvImageError naming what is wrong."""
    if len(data) < NV_IMAGE_SIZE:
        raise NvImageError(f"{len(data)} bytes, an image has {NV_IMAGE_SIZE}")
    image = data[:NV_IMAGE_SIZE]
    if image[:2] != NV_MAGIC:
        raise NvImageError(f"no image: magic {image[:2].hex()}, not {NV_MAGIC.hex()}")
    layout = int.from_bytes(image[2:4], "little")
    if layout != NV_LAYOUT_ID:
        raise NvImageError(
            f"layout 0x{layout:04X} of another register table (this one: 0x{NV_LAYOUT_ID:04X})"
        )
    end = NV_IMAGE_SIZE - NV_CRC_SIZE
    if crc16(image[:end]) != int.from_bytes(image[end:], "little"):
        raise NvImageError("bad CRC")
    values: dict[int, int] = {}
    at = NV_HEADER_SIZE
    for reg in PERSISTENT_REGISTERS:
        width = _width(reg)
        raw = int.from_bytes(image[at : at + width], "little", signed=reg.type in SIGNED_REG_TYPES)
        if not reg.minimum <= raw <= reg.maximum:
            raise NvImageError(f"{reg.name} {raw} outside [{reg.minimum}, {reg.maximum}]")
        values[reg.address] = raw
        at += width
    return NvImage(values, int.from_bytes(image[4:8], "little"))
