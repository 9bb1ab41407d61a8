"""The shape of one row of the register map: a fixed-point integer register as the MCU holds it."""

from __future__ import annotations

from dataclasses import dataclass

from protocol.constants import REG_TYPE_BITS, SIGNED_REG_TYPES, Access, DeviceKind, RegType


def type_limits(reg_type: RegType) -> tuple[int, int]:
    """Smallest and largest integer the storage type holds (two's complement for signed types)."""
    bits = REG_TYPE_BITS[reg_type]
    if reg_type in SIGNED_REG_TYPES:
        return -(1 << (bits - 1)), (1 << (bits - 1)) - 1
    return 0, (1 << bits) - 1


@dataclass(frozen=True, slots=True)
class Register:
    """One register: engineering value = raw * scale (in ``unit``); raw must lie in [minimum, maximum].

    ``idle_only`` registers are written only while MODE is idle (the board answers WRONG_MODE otherwise):
    a gain bank spans two WriteRequests, and a running controller must never see half of it.

    ``persistent`` registers are the board's configuration (calibration, gains, limits): an NV_COMMAND
    SAVE writes them into the board's non-volatile store, and every reset and power-up restores them from
    it (``protocol.nvstore``); the others (mode, setpoints, excitation settings) return to their defaults.
    """

    name: str
    address: int
    device: DeviceKind
    type: RegType
    scale: float
    unit: str
    minimum: int
    maximum: int
    access: Access
    default: int
    doc: str
    idle_only: bool = False
    persistent: bool = False

    def __post_init__(self) -> None:
        low, high = type_limits(self.type)
        if not 0 <= self.address <= 0xFE:
            raise ValueError(f"register {self.name}: address {self.address:#x} not in 0x00..0xFE")
        if not low <= self.minimum <= self.maximum <= high:
            raise ValueError(
                f"register {self.name}: range [{self.minimum}, {self.maximum}] "
                f"not within {self.type} [{low}, {high}]"
            )
        if not self.minimum <= self.default <= self.maximum:
            raise ValueError(
                f"register {self.name}: default {self.default} outside [{self.minimum}, {self.maximum}]"
            )
        if self.scale <= 0:
            raise ValueError(f"register {self.name}: scale must be positive, got {self.scale}")
        if not self.doc:
            raise ValueError(f"register {self.name}: missing doc")
        if self.persistent and self.access is not Access.RW:
            raise ValueError(f"register {self.name}: only a read-write register can be persistent")

    @property
    def readable(self) -> bool:
        """True unless write-only."""
        return self.access is not Access.WO

    @property
    def writable(self) -> bool:
        """True unless read-only."""
        return self.access is not Access.RO

    @property
    def wire_signed(self) -> bool:
        """Whether the 4-byte wire value is two's complement (every type except u32)."""
        return self.type is not RegType.U32
