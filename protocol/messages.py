"""The typed messages: frozen dataclasses, validated on construction (a bad field raises MessageError).

Every message starts with ``address`` (the I2C address the frame is for, or from) and ``seq`` (u8; a reply
echoes its request's address and seq; for Telemetry it is the stream's frame counter). Sequence fields accept
any iterable and are stored as tuples. Wire layouts are in ``protocol.codec`` and docs/protocol.md.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import ClassVar, NamedTuple

from protocol.constants import (
    BRIDGE_ADDRESS,
    GENERAL_CALL_ADDRESS,
    MAX_KEEPALIVE_BOARDS,
    MAX_READ_REGISTERS,
    MAX_STREAM_BOARDS,
    MAX_SYNC_ENTRIES,
    MAX_TELEMETRY_SAMPLES,
    MAX_WRITE_REGISTERS,
    NO_REGISTER,
    DeviceKind,
    ErrorCode,
    MessageType,
)
from protocol.errors import MessageError
from protocol.registers import device_kind_for_address, wire_signed

U8_MAX = 0xFF
U16_MAX = 0xFFFF
U32_MAX = 0xFFFF_FFFF
I16_MIN, I16_MAX = -0x8000, 0x7FFF
I32_MIN, I32_MAX = -0x8000_0000, 0x7FFF_FFFF


def _check_int(owner: str, name: str, value: object, low: int, high: int) -> None:
    if not isinstance(value, int) or isinstance(value, bool):
        raise MessageError(owner, name, f"must be an int, got {type(value).__name__} {value!r}")
    if not low <= value <= high:
        raise MessageError(owner, name, f"{value} outside [{low}, {high}]")


def _check_device_address(owner: str, address: int) -> DeviceKind:
    """The frame goes to/comes from a device (bridge, actuator or fixture), not the general call."""
    _check_int(owner, "address", address, 0, U8_MAX)
    kind = device_kind_for_address(address)
    if kind is None:
        raise MessageError(owner, "address", f"{address:#04x} is not a bridge, actuator or fixture address")
    return kind


def _check_reply_address(owner: str, address: int) -> None:
    """A reply comes from a device, or from the bridge on behalf of the general call (SyncWrite)."""
    if address != GENERAL_CALL_ADDRESS:
        _check_device_address(owner, address)


def _check_fixed_address(owner: str, address: int, expected: int) -> None:
    _check_int(owner, "address", address, 0, U8_MAX)
    if address != expected:
        raise MessageError(owner, "address", f"must be {expected:#04x}, got {address:#04x}")


def _check_count(owner: str, name: str, items: tuple[object, ...], low: int, high: int) -> None:
    if not low <= len(items) <= high:
        raise MessageError(owner, name, f"{len(items)} items, must be {low}..{high}")


def _check_value(owner: str, name: str, kind: DeviceKind | None, register: int, value: int) -> None:
    """A register value fits its 4-byte wire form: i32, or u32 for u32 registers."""
    if wire_signed(kind, register):
        _check_int(owner, name, value, I32_MIN, I32_MAX)
    else:
        _check_int(owner, name, value, 0, U32_MAX)


def _freeze(obj: object, attr: str, items: Iterable[object]) -> tuple[object, ...]:
    frozen = tuple(items)
    object.__setattr__(obj, attr, frozen)
    return frozen


class RegisterValue(NamedTuple):
    """One (register address, raw value) pair; plain 2-tuples are accepted wherever this is."""

    register: int
    value: int


class SyncEntry(NamedTuple):
    """One SyncWrite entry: write ``value`` to ``register`` of the board at ``board``."""

    board: int
    register: int
    value: int


@dataclass(frozen=True, slots=True)
class IdentifyRequest:
    """Ask a device who it is."""

    TYPE: ClassVar[MessageType] = MessageType.IDENTIFY_REQUEST
    address: int
    seq: int

    def __post_init__(self) -> None:
        _check_device_address("IdentifyRequest", self.address)
        _check_int("IdentifyRequest", "seq", self.seq, 0, U8_MAX)


@dataclass(frozen=True, slots=True)
class IdentifyReply:
    """Who the device is: protocol and firmware versions, kind, id and capability bits."""

    TYPE: ClassVar[MessageType] = MessageType.IDENTIFY_REPLY
    address: int
    seq: int
    protocol_major: int
    protocol_minor: int
    device_kind: int
    firmware_major: int
    firmware_minor: int
    firmware_patch: int
    board_id: int
    capabilities: int

    def __post_init__(self) -> None:
        name = "IdentifyReply"
        _check_device_address(name, self.address)
        for attr in ("seq", "protocol_major", "protocol_minor", "device_kind", "firmware_major",
                     "firmware_minor", "firmware_patch"):  # fmt: skip
            _check_int(name, attr, getattr(self, attr), 0, U8_MAX)
        _check_int(name, "board_id", self.board_id, 0, U32_MAX)
        _check_int(name, "capabilities", self.capabilities, 0, U16_MAX)

    @property
    def protocol_version(self) -> tuple[int, int]:
        """(major, minor)."""
        return (self.protocol_major, self.protocol_minor)


@dataclass(frozen=True, slots=True)
class ReadRequest:
    """Read 1..11 registers; the reply has them in this order, or one ErrorReply for the first refused."""

    TYPE: ClassVar[MessageType] = MessageType.READ_REQUEST
    address: int
    seq: int
    registers: tuple[int, ...]

    def __post_init__(self) -> None:
        name = "ReadRequest"
        _check_device_address(name, self.address)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        regs = _freeze(self, "registers", self.registers)
        _check_count(name, "registers", regs, 1, MAX_READ_REGISTERS)
        for i, reg in enumerate(regs):
            _check_int(name, f"registers[{i}]", reg, 0, U8_MAX)


@dataclass(frozen=True, slots=True)
class ReadReply:
    """Register values read, as (register, raw value) pairs in request order."""

    TYPE: ClassVar[MessageType] = MessageType.READ_REPLY
    address: int
    seq: int
    values: tuple[RegisterValue, ...]

    def __post_init__(self) -> None:
        name = "ReadReply"
        kind = _check_device_address(name, self.address)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        pairs = _freeze(self, "values", (RegisterValue(*p) for p in self.values))
        _check_count(name, "values", pairs, 1, MAX_READ_REGISTERS)
        for i, (reg, value) in enumerate(pairs):  # type: ignore[misc]
            _check_int(name, f"values[{i}].register", reg, 0, U8_MAX)
            _check_value(name, f"values[{i}].value", kind, reg, value)

    def as_dict(self) -> dict[int, int]:
        """Register address -> raw value."""
        return {reg: value for reg, value in self.values}


@dataclass(frozen=True, slots=True)
class WriteRequest:
    """Write 1..11 registers atomically: the board checks all, then applies all in order, or none."""

    TYPE: ClassVar[MessageType] = MessageType.WRITE_REQUEST
    address: int
    seq: int
    writes: tuple[RegisterValue, ...]

    def __post_init__(self) -> None:
        name = "WriteRequest"
        kind = _check_device_address(name, self.address)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        pairs = _freeze(self, "writes", (RegisterValue(*p) for p in self.writes))
        _check_count(name, "writes", pairs, 1, MAX_WRITE_REGISTERS)
        for i, (reg, value) in enumerate(pairs):  # type: ignore[misc]
            _check_int(name, f"writes[{i}].register", reg, 0, U8_MAX)
            _check_value(name, f"writes[{i}].value", kind, reg, value)


@dataclass(frozen=True, slots=True)
class WriteReply:
    """Acknowledges a WriteRequest, SyncWrite or StreamConfig. ``tick``: the bridge's TICK when answered."""

    TYPE: ClassVar[MessageType] = MessageType.WRITE_REPLY
    address: int
    seq: int
    tick: int

    def __post_init__(self) -> None:
        _check_reply_address("WriteReply", self.address)
        _check_int("WriteReply", "seq", self.seq, 0, U8_MAX)
        _check_int("WriteReply", "tick", self.tick, 0, U32_MAX)


@dataclass(frozen=True, slots=True)
class ErrorReply:
    """A refused request: ``code``, the offending ``register`` (NO_REGISTER if none) and the ``board``
    concerned (defaults to ``address``; for a SyncWrite, the entry's board)."""

    TYPE: ClassVar[MessageType] = MessageType.ERROR_REPLY
    address: int
    seq: int
    code: ErrorCode | int
    register: int = NO_REGISTER
    board: int = field(default=-1)

    def __post_init__(self) -> None:
        name = "ErrorReply"
        _check_reply_address(name, self.address)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        _check_int(name, "code", self.code, 1, U8_MAX)
        if not isinstance(self.code, ErrorCode) and self.code in ErrorCode._value2member_map_:
            object.__setattr__(self, "code", ErrorCode(self.code))
        _check_int(name, "register", self.register, 0, U8_MAX)
        if self.board == -1:
            object.__setattr__(self, "board", self.address)
        _check_int(name, "board", self.board, 0, U8_MAX)


@dataclass(frozen=True, slots=True)
class SyncWrite:
    """Broadcast writes (general call, address 0x00), applied by the bridge at the start of device tick
    ``at_tick`` (0 = the next tick), each board's entries atomically. 1..8 entries."""

    TYPE: ClassVar[MessageType] = MessageType.SYNC_WRITE
    address: int
    seq: int
    at_tick: int
    writes: tuple[SyncEntry, ...]

    def __post_init__(self) -> None:
        name = "SyncWrite"
        _check_fixed_address(name, self.address, GENERAL_CALL_ADDRESS)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        _check_int(name, "at_tick", self.at_tick, 0, U32_MAX)
        entries = _freeze(self, "writes", (SyncEntry(*e) for e in self.writes))
        _check_count(name, "writes", entries, 1, MAX_SYNC_ENTRIES)
        for i, (board, reg, value) in enumerate(entries):  # type: ignore[misc]
            _check_int(name, f"writes[{i}].board", board, 0, U8_MAX)
            _check_int(name, f"writes[{i}].register", reg, 0, U8_MAX)
            _check_value(name, f"writes[{i}].value", device_kind_for_address(board), reg, value)


@dataclass(frozen=True, slots=True)
class StreamConfig:
    """Telemetry every ``period_ticks`` ticks (0 = off) for ``boards`` (addresses, in sample order)."""

    TYPE: ClassVar[MessageType] = MessageType.STREAM_CONFIG
    address: int
    seq: int
    period_ticks: int
    boards: tuple[int, ...]

    def __post_init__(self) -> None:
        name = "StreamConfig"
        _check_fixed_address(name, self.address, BRIDGE_ADDRESS)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        _check_int(name, "period_ticks", self.period_ticks, 0, U16_MAX)
        boards = _freeze(self, "boards", self.boards)
        _check_count(name, "boards", boards, 0, MAX_STREAM_BOARDS)
        for i, board in enumerate(boards):
            _check_int(name, f"boards[{i}]", board, 0, U8_MAX)


@dataclass(frozen=True, slots=True)
class KeepAlive:
    """Feed the host watchdog of exactly the ``boards`` listed (actuator addresses, each once); an empty list
    is a ping. Answered with WriteReply, or ErrorReply NO_SUCH_BOARD / BAD_VALUE naming the board."""

    TYPE: ClassVar[MessageType] = MessageType.KEEPALIVE
    address: int
    seq: int
    boards: tuple[int, ...]

    def __post_init__(self) -> None:
        name = "KeepAlive"
        _check_fixed_address(name, self.address, BRIDGE_ADDRESS)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        boards = _freeze(self, "boards", self.boards)
        _check_count(name, "boards", boards, 0, MAX_KEEPALIVE_BOARDS)
        for i, board in enumerate(boards):
            _check_int(name, f"boards[{i}]", board, 0, U8_MAX)


class _BoardSampleFields(NamedTuple):
    board: int
    position_counts: int
    force_count: int
    pwm: int
    setpoint: int
    mode: int
    status: int
    faults: int


class BoardSample(_BoardSampleFields):
    """One board's sample in a Telemetry frame (an immutable named tuple, validated on construction).

    position_counts: encoder, 0.01 mm per count; force_count: ADC count n_p of eq (40)
    (force_n = 104.9074 - 0.8437 n_p); pwm: duty sent to the valves (-255..255); setpoint: active setpoint in
    the mode's unit (position: counts; force: 0.01 N; open loop / excitation: PWM; idle: 0); mode: Mode;
    status / faults: StatusBit / FaultBit masks.

    A named tuple rather than a dataclass because telemetry decoding builds thousands per second: the
    decoder creates them from already range-safe struct fields without re-validating (``_from_wire``).
    """

    __slots__ = ()

    def __new__(cls, board: int, position_counts: int, force_count: int, pwm: int, setpoint: int, mode: int,
                status: int, faults: int) -> BoardSample:  # fmt: skip
        name = "BoardSample"
        _check_int(name, "board", board, 0, U8_MAX)
        _check_int(name, "position_counts", position_counts, I16_MIN, I16_MAX)
        _check_int(name, "force_count", force_count, I16_MIN, I16_MAX)
        _check_int(name, "pwm", pwm, I16_MIN, I16_MAX)
        _check_int(name, "setpoint", setpoint, I16_MIN, I16_MAX)
        _check_int(name, "mode", mode, 0, U8_MAX)
        _check_int(name, "status", status, 0, U8_MAX)
        _check_int(name, "faults", faults, 0, U8_MAX)
        return super().__new__(cls, board, position_counts, force_count, pwm, setpoint, mode, status, faults)

    @classmethod
    def _from_wire(cls, fields: tuple[int, ...]) -> BoardSample:
        """Build from the 8 fields struct-unpacked from the wire (ranges guaranteed by the format)."""
        return tuple.__new__(cls, fields)


@dataclass(frozen=True, slots=True)
class Telemetry:
    """Unsolicited, from the bridge: up to 4 board-samples, the first taken at device tick ``tick``: one
    tick's streamed boards in ascending address, or several whole ticks of 1-2 boards (:func:`sample_ticks`).

    ``seq`` counts telemetry frames (+1 per frame, wraps at 256); with several frames per tick they share
    ``tick``. Lost frames show as a seq gap, lost samples as a missing tick per board.
    """

    TYPE: ClassVar[MessageType] = MessageType.TELEMETRY
    address: int
    seq: int
    tick: int
    samples: tuple[BoardSample, ...]

    def __post_init__(self) -> None:
        name = "Telemetry"
        _check_fixed_address(name, self.address, BRIDGE_ADDRESS)
        _check_int(name, "seq", self.seq, 0, U8_MAX)
        _check_int(name, "tick", self.tick, 0, U32_MAX)
        samples = _freeze(self, "samples", self.samples)
        _check_count(name, "samples", samples, 0, MAX_TELEMETRY_SAMPLES)
        for i, sample in enumerate(samples):
            if not isinstance(sample, BoardSample):
                raise MessageError(
                    name, f"samples[{i}]", f"must be a BoardSample, got {type(sample).__name__}"
                )


def sample_ticks(message: Telemetry, period_ticks: int) -> list[int]:
    """The device tick of each sample of a telemetry frame (docs/protocol.md, "Telemetry batching").

    A bridge sends a tick's samples in ascending board address, and a frame that carries several ticks
    (TELEMETRY_BATCH) carries whole ones: a sample whose board is not above the previous sample's begins
    the next telemetry tick, ``period_ticks`` (0 counts as 1) after the one before. A frame of one tick
    gives every sample the frame's tick."""
    step = period_ticks if period_ticks > 0 else 1
    tick = message.tick
    ticks: list[int] = []
    previous = -1
    for sample in message.samples:
        if sample.board <= previous:
            tick += step
        previous = sample.board
        ticks.append(tick)
    return ticks


Message = (
    IdentifyRequest
    | IdentifyReply
    | ReadRequest
    | ReadReply
    | WriteRequest
    | WriteReply
    | ErrorReply
    | SyncWrite
    | StreamConfig
    | KeepAlive
    | Telemetry
)
"""Any message the codec encodes and decodes."""

MESSAGE_CLASSES: dict[MessageType, type[Message]] = {
    cls.TYPE: cls
    for cls in (
        IdentifyRequest,
        IdentifyReply,
        ReadRequest,
        ReadReply,
        WriteRequest,
        WriteReply,
        ErrorReply,
        SyncWrite,
        StreamConfig,
        KeepAlive,
        Telemetry,
    )
}
"""Message type code -> class."""
