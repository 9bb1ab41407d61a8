"""Names, units and wire values: register names to addresses and engineering values to raw integers,
through the protocol's table (telemetry samples are converted by :func:`bench.records.sample_from_wire`)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping

from bench.errors import InvalidRegisterValue, UnknownRegister, UsageError
from protocol.constants import DeviceKind, ErrorCode
from protocol.errors import RegisterError
from protocol.register_model import Register
from protocol.registers import by_name, device_kind_for_address, find
from protocol.values import to_engineering, to_raw


def device_kind(address: int) -> DeviceKind:
    """The device kind at ``address``; UsageError for the general call and reserved addresses."""
    if not isinstance(address, int) or isinstance(address, bool):
        raise UsageError(f"device address must be an int, got {address!r}")
    kind = device_kind_for_address(address)
    if kind is None:
        raise UsageError(f"0x{address:02X} is not a bridge, actuator or fixture address")
    return kind


def register(address: int, name: str) -> Register:
    """The register called ``name`` on the device at ``address`` (UnknownRegister names both)."""
    kind = device_kind(address)
    try:
        return by_name(name, kind)
    except RegisterError:
        raise UnknownRegister(address, name, kind.name.lower()) from None


def readable(address: int, names: Iterable[str]) -> list[Register]:
    """Resolve names for a read; a write-only register is refused before anything is sent."""
    regs = [register(address, name) for name in names]
    if not regs:
        raise UsageError("read needs at least one register name")
    for reg in regs:
        if not reg.readable:
            raise InvalidRegisterValue(
                address, reg.name, ErrorCode.WRITE_ONLY, "is write-only and cannot be read"
            )
    return regs


def raw_writes(address: int, values: Mapping[str, float]) -> list[tuple[Register, int]]:
    """Engineering values -> (register, raw) pairs, checked against access and range before sending."""
    if not values:
        raise UsageError("write needs at least one register value")
    pairs: list[tuple[Register, int]] = []
    for name, value in values.items():
        reg = register(address, name)
        if not reg.writable:
            raise InvalidRegisterValue(address, reg.name, ErrorCode.READ_ONLY, "is read-only")
        if isinstance(value, bool):
            value = int(value)
        if not isinstance(value, int | float):
            raise InvalidRegisterValue(
                address, reg.name, ErrorCode.BAD_VALUE, f"value {value!r} is not a number"
            )
        try:
            raw = to_raw(reg, value, reg.device)
        except RegisterError as exc:
            raise InvalidRegisterValue(address, reg.name, exc.code, str(exc)) from None
        pairs.append((reg, raw))
    return pairs


def raw_pairs(address: int, values: Mapping[str, int]) -> list[tuple[Register, int]]:
    """Raw integer values by name, unchecked beyond the wire's 32 bits (the board does the checking)."""
    if not values:
        raise UsageError("write needs at least one register value")
    pairs = []
    for name, raw in values.items():
        if not isinstance(raw, int) or isinstance(raw, bool):
            raise UsageError(f"raw value of {name} must be an int, got {raw!r}")
        pairs.append((register(address, name), raw))
    return pairs


def engineering(reg: Register, raw: int) -> float | int:
    """Raw -> engineering value in the register's unit (an int when the scale is 1)."""
    try:
        return to_engineering(reg, raw, reg.device)
    except RegisterError:
        return raw * reg.scale  # the board holds a value outside the table's range: report it as it is


def register_name(address: int, register_address: int) -> str | None:
    """The name of register ``register_address`` on the device at ``address``, if the table has one."""
    kind = device_kind_for_address(address)
    if kind is None:
        return None
    reg = find(kind, register_address)
    return reg.name if reg is not None else None
