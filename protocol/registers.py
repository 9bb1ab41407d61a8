"""Lookups and access/range checks on the register map (``protocol.register_map``).

Checks return the ErrorReply code a board answers (or None when fine) so firmware can use them directly;
the ``require_*`` variants raise ``RegisterError`` carrying that code, for host code.
"""

from __future__ import annotations

from typing import Final

from protocol.constants import (
    ACTUATOR_ADDRESS_MAX,
    ACTUATOR_ADDRESS_MIN,
    BRIDGE_ADDRESS,
    FIXTURE_ADDRESS,
    DeviceKind,
    ErrorCode,
)
from protocol.errors import RegisterError
from protocol.register_map import REGISTER_TABLES
from protocol.register_model import Register

ADDRESS_SPACE: Final = 256
"""Register addresses are u8."""


def _index(table: tuple[Register, ...]) -> tuple[Register | None, ...]:
    slots: list[Register | None] = [None] * ADDRESS_SPACE
    for reg in table:
        if slots[reg.address] is not None:
            raise ValueError(
                f"register address {reg.address:#04x} used twice ({slots[reg.address]} and {reg})"
            )
        slots[reg.address] = reg
    return tuple(slots)


_BY_ADDRESS: Final[dict[DeviceKind, tuple[Register | None, ...]]] = {
    kind: _index(table) for kind, table in REGISTER_TABLES.items()
}
_BY_NAME: Final[dict[DeviceKind, dict[str, Register]]] = {
    kind: {reg.name: reg for reg in table} for kind, table in REGISTER_TABLES.items()
}
for _kind, _table in REGISTER_TABLES.items():
    if len(_BY_NAME[_kind]) != len(_table):
        raise ValueError(f"duplicate register name in the {_kind.name} table")


def device_kind_for_address(address: int) -> DeviceKind | None:
    """The device kind at an I2C address (None for the general call and reserved addresses)."""
    if address == BRIDGE_ADDRESS:
        return DeviceKind.BRIDGE
    if address == FIXTURE_ADDRESS:
        return DeviceKind.FIXTURE
    if ACTUATOR_ADDRESS_MIN <= address <= ACTUATOR_ADDRESS_MAX:
        return DeviceKind.ACTUATOR
    return None


def registers(kind: DeviceKind) -> tuple[Register, ...]:
    """Every register of a device kind, in address order."""
    return REGISTER_TABLES[kind]


def address_table(kind: DeviceKind) -> tuple[Register | None, ...]:
    """256 slots indexed by register address (None where no register exists): O(1) lookup for firmware."""
    return _BY_ADDRESS[kind]


def find(kind: DeviceKind, address: int) -> Register | None:
    """The register at ``address`` on ``kind``, or None."""
    if 0 <= address < ADDRESS_SPACE:
        return _BY_ADDRESS[kind][address]
    return None


def by_address(kind: DeviceKind, address: int) -> Register:
    """The register at ``address`` on ``kind``; raises RegisterError(UNKNOWN_REGISTER)."""
    reg = find(kind, address)
    if reg is None:
        raise RegisterError(
            ErrorCode.UNKNOWN_REGISTER, f"no {kind.name.lower()} register at address {address:#04x}"
        )
    return reg


def by_name(name: str, kind: DeviceKind = DeviceKind.ACTUATOR) -> Register:
    """The register called ``name`` on ``kind``; raises RegisterError(UNKNOWN_REGISTER)."""
    try:
        return _BY_NAME[kind][name]
    except KeyError:
        raise RegisterError(
            ErrorCode.UNKNOWN_REGISTER, f"no {kind.name.lower()} register named {name!r}"
        ) from None


def find_by_name(kind: DeviceKind, name: str) -> Register | None:
    """The register called ``name`` on ``kind``, or None."""
    return _BY_NAME[kind].get(name)


def resolve(register: str | Register, kind: DeviceKind = DeviceKind.ACTUATOR) -> Register:
    """Accept a Register or its name."""
    return register if isinstance(register, Register) else by_name(register, kind)


def wire_signed(kind: DeviceKind | None, address: int) -> bool:
    """Whether the register's 4-byte wire value is two's complement. Unknown registers are signed."""
    reg = find(kind, address) if kind is not None else None
    return True if reg is None else reg.wire_signed


def check_raw(register: str | Register, raw: int, kind: DeviceKind = DeviceKind.ACTUATOR) -> ErrorCode | None:
    """OUT_OF_RANGE if ``raw`` is outside the register's [minimum, maximum], else None."""
    reg = resolve(register, kind)
    if not reg.minimum <= raw <= reg.maximum:
        return ErrorCode.OUT_OF_RANGE
    return None


def check_read(kind: DeviceKind, address: int) -> ErrorCode | None:
    """The code a board answers to a read of ``address``: UNKNOWN_REGISTER, WRITE_ONLY or None."""
    reg = find(kind, address)
    if reg is None:
        return ErrorCode.UNKNOWN_REGISTER
    if not reg.readable:
        return ErrorCode.WRITE_ONLY
    return None


def check_write(kind: DeviceKind, address: int, raw: int) -> ErrorCode | None:
    """The code a board answers to a write: UNKNOWN_REGISTER, READ_ONLY, OUT_OF_RANGE or None.

    Mode-dependent refusals (WRONG_MODE for ``idle_only`` registers, FAULT_ACTIVE) are the board's to add.
    """
    reg = find(kind, address)
    if reg is None:
        return ErrorCode.UNKNOWN_REGISTER
    if not reg.writable:
        return ErrorCode.READ_ONLY
    if not reg.minimum <= raw <= reg.maximum:
        return ErrorCode.OUT_OF_RANGE
    return None


def require_raw(register: str | Register, raw: int, kind: DeviceKind = DeviceKind.ACTUATOR) -> int:
    """Return ``raw`` if in range; raise RegisterError(OUT_OF_RANGE) naming the register otherwise."""
    reg = resolve(register, kind)
    if check_raw(reg, raw) is not None:
        raise RegisterError(
            ErrorCode.OUT_OF_RANGE, f"{reg.name} raw value {raw} outside [{reg.minimum}, {reg.maximum}]"
        )
    return raw


def defaults(kind: DeviceKind) -> dict[int, int]:
    """Register address -> default raw value, for every register of ``kind``."""
    return {reg.address: reg.default for reg in REGISTER_TABLES[kind]}
