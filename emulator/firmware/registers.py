"""A device's register file: the raw integer values of the protocol's register table, as the MCU holds them.

Built from ``protocol.register_map`` (the one table), initialised to each register's default. Reads and
writes from the host go through :meth:`RegisterFile.check_read` / :meth:`RegisterFile.check_write` (or
:meth:`RegisterFile.check_pair` per register), which return the protocol's ErrorReply code and the offending
register (or None) and change nothing; a write is then applied with :meth:`RegisterFile.apply` - all of it
or, if any check failed, none of it. These are the table's checks only; a device with rules of its own adds
them in between (the actuator board's are in :mod:`emulator.firmware.rules`). The firmware itself updates
read-only registers with :meth:`RegisterFile.set_raw`, which bypasses the access check but not the storage
range.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

from protocol.constants import PROTOCOL_MAJOR, PROTOCOL_MINOR, DeviceKind, ErrorCode
from protocol.firmware import BOARD_ID_BASE, FIRMWARE_VERSION
from protocol.messages import IdentifyReply
from protocol.register_model import Register
from protocol.registers import ADDRESS_SPACE, address_table, by_name, registers
from protocol.version import pack_version

__all__ = ["BOARD_ID_BASE", "FIRMWARE_VERSION", "RegisterFile", "RegisterIssue"]

RegisterIssue = tuple[ErrorCode, int]
"""(ErrorReply code, offending register address) of a refused request."""


class RegisterFile:
    """Raw values of every register of one device kind, indexed by address."""

    __slots__ = ("_identity", "_overrides", "_table", "_values", "kind")

    def __init__(self, kind: DeviceKind, overrides: Mapping[str, int] | None = None) -> None:
        self.kind = kind
        self._table: tuple[Register | None, ...] = address_table(kind)
        self._values: list[int] = [0] * ADDRESS_SPACE
        self._overrides = {by_name(name, kind).address: raw for name, raw in (overrides or {}).items()}
        self._identity: tuple[int, int, int, int] | None = None
        self.reset()

    def reset(self) -> None:
        """Every register back to its power-up value: the table's default, or the override the file was
        built with, and the identity block last set."""
        for reg in registers(self.kind):
            self._values[reg.address] = reg.default
        for address, raw in self._overrides.items():
            self.set_raw(address, raw)
        if self._identity is not None:
            self.set_identity(*self._identity)

    def set_identity(self, board_id: int, capabilities: int, target: int = 0, build: int = 0) -> None:
        """Fill the identity block every device kind shares: protocol version (major << 8 | minor),
        firmware version (major << 16 | minor << 8 | patch), board id and capabilities bitfield, and which
        firmware build answers (FIRMWARE_TARGET, FIRMWARE_BUILD; kept through :meth:`reset`)."""
        self._identity = (board_id, int(capabilities), int(target), build)
        major, minor, patch = FIRMWARE_VERSION
        self.set_raw(self._address("PROTOCOL_VERSION"), pack_version(PROTOCOL_MAJOR, PROTOCOL_MINOR))
        self.set_raw(self._address("FIRMWARE_VERSION"), (major << 16) | (minor << 8) | patch)
        self.set_raw(self._address("BOARD_ID"), board_id)
        self.set_raw(self._address("CAPABILITIES"), int(capabilities))
        self.set_raw(self._address("FIRMWARE_TARGET"), int(target))
        self.set_raw(self._address("FIRMWARE_BUILD"), build)

    def identify_reply(self, address: int, seq: int) -> IdentifyReply:
        """This device's answer to an IdentifyRequest, from its identity block."""
        major, minor, patch = FIRMWARE_VERSION
        return IdentifyReply(
            address,
            seq,
            PROTOCOL_MAJOR,
            PROTOCOL_MINOR,
            int(self.kind),
            major,
            minor,
            patch,
            self.raw_by_name("BOARD_ID"),
            self.raw_by_name("CAPABILITIES"),
        )

    def _address(self, name: str) -> int:
        return by_name(name, self.kind).address

    def register(self, address: int) -> Register | None:
        """The table row at ``address`` (None if no register lives there)."""
        return self._table[address] if 0 <= address < ADDRESS_SPACE else None

    def raw(self, address: int) -> int:
        """Current raw value at ``address`` (no checks; for the firmware)."""
        return self._values[address]

    def raw_by_name(self, name: str) -> int:
        """Current raw value of the register called ``name``."""
        return self._values[by_name(name, self.kind).address]

    def engineering(self, address: int) -> float:
        """Current value in the register's unit: raw * scale."""
        reg = self._table[address]
        if reg is None:
            raise KeyError(f"no {self.kind.name.lower()} register at address {address:#04x}")
        return self._values[address] * reg.scale

    def set_raw(self, address: int, raw: int) -> None:
        """Firmware-side update (read-only registers included), refused if outside the register's range."""
        reg = self._table[address] if 0 <= address < ADDRESS_SPACE else None
        if reg is None:
            raise KeyError(f"no {self.kind.name.lower()} register at address {address:#04x}")
        if not reg.minimum <= raw <= reg.maximum:
            raise ValueError(f"{reg.name}: raw value {raw} outside [{reg.minimum}, {reg.maximum}]")
        self._values[address] = raw

    def check_read(self, addresses: Iterable[int]) -> RegisterIssue | None:
        """UNKNOWN_REGISTER or WRITE_ONLY for the first address that cannot be read, else None."""
        for address in addresses:
            reg = self.register(address)
            if reg is None:
                return ErrorCode.UNKNOWN_REGISTER, address
            if not reg.readable:
                return ErrorCode.WRITE_ONLY, address
        return None

    def read(self, addresses: Iterable[int]) -> list[tuple[int, int]]:
        """(address, raw) pairs, in order (call :meth:`check_read` first)."""
        return [(address, self._values[address]) for address in addresses]

    def check_pair(self, address: int, raw: int, seen: set[int]) -> RegisterIssue | None:
        """Why the table refuses writing ``raw`` to ``address``, or None; ``seen`` holds the addresses
        already in the same write (the caller's set; ``address`` is added to it).

        In order: UNKNOWN_REGISTER, READ_ONLY, OUT_OF_RANGE (raw outside [min, max]), BAD_VALUE (the
        register appears twice in the write).
        """
        reg = self.register(address)
        if reg is None:
            return ErrorCode.UNKNOWN_REGISTER, address
        if not reg.writable:
            return ErrorCode.READ_ONLY, address
        if not reg.minimum <= raw <= reg.maximum:
            return ErrorCode.OUT_OF_RANGE, address
        if address in seen:
            return ErrorCode.BAD_VALUE, address
        seen.add(address)
        return None

    def check_write(self, pairs: Sequence[tuple[int, int]], idle: bool = True) -> RegisterIssue | None:
        """The first reason the table refuses the whole write (:meth:`check_pair` on each pair in order), or
        None. For devices without rules of their own, the bridge and the fixture: they are never anything
        but idle, and ``idle`` is accepted for their calls only (no register of theirs is idle-only)."""
        seen: set[int] = set()
        for address, raw in pairs:
            issue = self.check_pair(address, raw, seen)
            if issue is not None:
                return issue
        return None

    def apply(self, pairs: Iterable[tuple[int, int]]) -> None:
        """Store checked values (call :meth:`check_write` first)."""
        for address, raw in pairs:
            self._values[address] = raw
