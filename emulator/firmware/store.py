"""The board's non-volatile memory and what the firmware does with it: save, restore, erase.

:class:`NvMemory` is the memory itself, as an EEPROM holds it: NV_IMAGE_SIZE bytes, 0xFF when erased,
written whole by a SAVE. It is plain data (no I/O): whoever builds the board may give it a ``written``
callback, called with the new bytes after every write (the emulator's ``--nv-store FILE`` keeps the file
there). The functions below are the firmware's side, on the board's register file, with the image format
of :mod:`protocol.nvstore` (the C core's ``firmware/src/pn_nvstore.c`` writes and reads the same bytes):

- :func:`load` at every reset and power-up, and for NV_COMMAND RESTORE: a valid image's values into the
  persistent registers, all or nothing (NV_STATUS LOADED, REFUSED or BLANK);
- :func:`save` for NV_COMMAND SAVE: the persistent registers into a new image (NV_SAVES counts up);
- :func:`erase` for NV_COMMAND ERASE: the memory erased; the registers keep their values until the next
  reset, which then finds a blank store and leaves the firmware's defaults.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Final

from emulator.firmware.registers import RegisterFile
from protocol.constants import DeviceKind, NvStatus
from protocol.nvstore import (
    NV_ERASED_BYTE,
    NV_IMAGE_SIZE,
    PERSISTENT_REGISTERS,
    NvImageError,
    is_blank,
    pack_image,
    unpack_image,
)
from protocol.registers import by_name

_KIND = DeviceKind.ACTUATOR
R_NV_STATUS: Final = by_name("NV_STATUS", _KIND).address
R_NV_SAVES: Final = by_name("NV_SAVES", _KIND).address
_PERSISTENT: Final = tuple(r.address for r in PERSISTENT_REGISTERS)


class NvMemory:
    """NV_IMAGE_SIZE bytes of non-volatile memory (erased: 0xFF), with an optional ``written`` callback."""

    __slots__ = ("data", "written")

    def __init__(self, data: bytes | None = None, written: Callable[[bytes], None] | None = None) -> None:
        self.data = bytearray([NV_ERASED_BYTE] * NV_IMAGE_SIZE)
        if data:
            self.data[: min(len(data), NV_IMAGE_SIZE)] = data[:NV_IMAGE_SIZE]
        self.written = written

    def write(self, image: bytes) -> None:
        """Store ``image`` (the whole memory), then tell the callback."""
        self.data[:] = image[:NV_IMAGE_SIZE].ljust(NV_IMAGE_SIZE, bytes([NV_ERASED_BYTE]))
        if self.written is not None:
            self.written(bytes(self.data))

    def erase(self) -> None:
        """Every byte to 0xFF, then tell the callback."""
        self.write(bytes([NV_ERASED_BYTE] * NV_IMAGE_SIZE))


def load(regs: RegisterFile, memory: NvMemory) -> NvStatus:
    """Load a valid image's values into the persistent registers (nothing of an invalid one); NV_STATUS
    and NV_SAVES say what was found."""
    data = bytes(memory.data)
    if is_blank(data):
        status, saves = NvStatus.BLANK, 0
    else:
        try:
            image = unpack_image(data)
        except NvImageError:
            status, saves = NvStatus.REFUSED, 0
        else:
            for address, raw in image.values.items():
                regs.set_raw(address, raw)
            status, saves = NvStatus.LOADED, image.saves
    regs.set_raw(R_NV_STATUS, int(status))
    regs.set_raw(R_NV_SAVES, saves)
    return status


def save(regs: RegisterFile, memory: NvMemory) -> None:
    """Write the persistent registers into the memory as a new image (one more save)."""
    saves = (regs.raw(R_NV_SAVES) + 1) & 0xFFFF_FFFF
    memory.write(pack_image({address: regs.raw(address) for address in _PERSISTENT}, saves))
    regs.set_raw(R_NV_SAVES, saves)
    regs.set_raw(R_NV_STATUS, int(NvStatus.LOADED))


def erase(regs: RegisterFile, memory: NvMemory) -> None:
    """Erase the memory; the registers keep their values until the next reset."""
    memory.erase()
    regs.set_raw(R_NV_SAVES, 0)
    regs.set_raw(R_NV_STATUS, int(NvStatus.BLANK))
