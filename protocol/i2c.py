"""The I2C transactions between the bridge (I2C master) and the devices behind it (actuator boards, fixture).

The host's frames end at the bridge; what crosses the I2C bus is this small format, spoken alike by the
Python firmware (``emulator/firmware``, ``emulator/bus``) and the C firmware (``firmware/``), so the
emulator's bus carries bytes and never knows which firmware sits at either end. The numbers below are
generated into ``pneumo_protocol.h`` (``PNEUMO_I2C_*``) and described in docs/protocol.md ("Between the
bridge and the boards").

Every transaction starts with the master's write: the 7-bit address, then a command byte and its data.
Commands with an answer continue with a read (repeated start) of ``[length u8][length bytes]``; a length
of 0 means "nothing to answer" (a board that has not finished, or dropped the request), which the bridge,
after its retries, reports to the host as BUS_TIMEOUT. A NACK of the address byte is NO_SUCH_BOARD. An
empty write (the address alone) is the bus scan's probe: it is acknowledged by any device there.

To one device:

- FORWARD: a host request's frame body as it arrived (header, payload and the host's CRC-16, no COBS);
  the device checks the CRC itself, so a request damaged on either hop is never executed. Answer: the
  reply's frame body (with its CRC), which the bridge COBS-encodes for the host.
- FEED: the host spoke to this board (a request at its address, a SyncWrite entry for it, a KeepAlive
  listing it): its watchdog starts over. No answer. The bridge alone decides what feeds a board.
- SAMPLE: answer the 12-byte board-sample of the last tick, exactly as Telemetry carries it.
- CHECK / APPLY: ``count u8`` then ``count`` x (register u8, value 4 bytes big-endian): would the device
  accept this write (CHECK, nothing changes), or apply it atomically (APPLY, all or nothing). Answer:
  ``[code u8][register u8]``, code 0 (and NO_REGISTER) when accepted. A SyncWrite is checked at arrival
  and applied at its tick this way; neither feeds a watchdog.

General calls (address 0x00, no answer), heard by every device:

- TICK: run one control period now. Device time is the bridge's: a board runs its control step on this
  call, so a SyncWrite applied before it lands on the same tick on every board, in every time mode.
- LATENESS: ``last_us u32, max_us u32, overrun u8``: the device clock's lateness of the tick about to run
  and the largest so far; ``overrun`` latches the boards' OVERRUN warning.
- STOP: every board goes idle at once (valves closed), nothing latched.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from enum import IntEnum
from typing import Final

from protocol.constants import (
    BOARD_SAMPLE_SIZE,
    MAX_BODY,
    MAX_SYNC_ENTRIES,
    NO_REGISTER,
    REGISTER_VALUE_SIZE,
    DeviceKind,
)
from protocol.registers import wire_signed


class Command(IntEnum):
    """The command byte of a transaction (the first byte the master writes)."""

    FORWARD = 0x01
    FEED = 0x02
    SAMPLE = 0x03
    CHECK = 0x04
    APPLY = 0x05
    TICK = 0x10
    LATENESS = 0x11
    STOP = 0x12


COMMAND_DOCS: Final[dict[Command, str]] = {
    Command.FORWARD: "A host request's frame body (CRC included); answer: the reply's frame body.",
    Command.FEED: "The host spoke to this board: its watchdog starts over. No answer.",
    Command.SAMPLE: "Answer the 12-byte board-sample of the last tick, as Telemetry carries it.",
    Command.CHECK: "count, (register, value u32) pairs: answer [code, register]; nothing changes.",
    Command.APPLY: "count, (register, value u32) pairs: applied atomically; answer [code, register].",
    Command.TICK: "General call: run one control period now.",
    Command.LATENESS: "General call: last_us u32, max_us u32, overrun u8 of the device clock.",
    Command.STOP: "General call: every board idle at once, nothing latched.",
}


ANSWER_HEADER_SIZE: Final = 1
"""The length byte that starts every answer."""
MAX_TRANSFER: Final = 1 + MAX_BODY
"""Longest write or answer on the bus: a command (or length) byte and a full frame body."""
WRITE_RESULT_SIZE: Final = 2
"""The answer of CHECK and APPLY: code u8, register u8."""
LATENESS_SIZE: Final = 1 + 4 + 4 + 1
"""A LATENESS general call: command, last_us, max_us, overrun."""
MAX_PAIRS: Final = MAX_SYNC_ENTRIES
"""Pairs in one CHECK or APPLY: a SyncWrite's entries for one device, at most."""
NOT_ANSWERED: Final = b"\x00"
"""The answer of a device that has nothing to say (length 0)."""

BIT_RATE_HZ: Final = 400_000
"""The bus clock (fast mode, which the ATmega328P's TWI and every Cortex-M0+ I2C support); one byte with
its acknowledge bit takes 9 clocks, 22.5 us."""
POLL_US: Final = 100
"""A device that acknowledged a write but has not built its answer yet answers length 0 (the busy answer);
the master reads it again after this long. A board takes a write into its receive ring at once and answers
from its main loop, so the answer's time is the firmware's own: on the ATmega328P at 16 MHz a SAMPLE takes
0.2 ms, a FORWARDed gain-bank write 4.4 ms, a write that changes CONTROL_LAW with bank rows 8.2 ms (every
bank is decoded again: 131,000 cycles), as measured in the loop (benchmarks/bench_firmware.py)."""
ANSWER_TIMEOUT_US: Final = 9500
"""How long the master keeps asking before it gives up: for an address to be acknowledged (a NACK: nobody
there, or a board whose receive ring is full), then NO_SUCH_BOARD; for a non-empty answer, then
BUS_TIMEOUT. It covers the slowest answer of the boards' firmware (8.2 ms, above) and stays below one tick,
so a request to an absent board is answered before the next tick and costs no device tick. A request that
reaches a board during its control period (up to 2.5 ms on the ATmega328P) waits for the period too: the
slowest write then outlasts the timeout (docs/firmware.md, "Bus timing")."""

_U32 = struct.Struct(">I")
_LATENESS = struct.Struct(">BIIB")
_SAMPLE = struct.Struct(">BhhhhBBB")
_VALUE_SIGNED = struct.Struct(">i")
_VALUE_UNSIGNED = struct.Struct(">I")
_U32_MAX: Final = 0xFFFF_FFFF

TICK_CALL: Final = bytes((Command.TICK,))
"""The TICK general call (sent once per tick)."""
STOP_CALL: Final = bytes((Command.STOP,))
FEED_WRITE: Final = bytes((Command.FEED,))
SAMPLE_WRITE: Final = bytes((Command.SAMPLE,))


class I2CFormatError(ValueError):
    """A transaction or an answer that does not follow the format."""


def answer(data: bytes) -> bytes:
    """A device's answer: the length byte, then ``data``."""
    if len(data) > MAX_BODY:
        raise I2CFormatError(f"an answer holds at most {MAX_BODY} bytes, got {len(data)}")
    return bytes((len(data),)) + data


def answer_data(raw: bytes) -> bytes:
    """The data of an answer read from the bus (empty for length 0); I2CFormatError if it is cut short."""
    if not raw:
        raise I2CFormatError("an answer starts with its length byte")
    size = raw[0]
    if len(raw) < ANSWER_HEADER_SIZE + size:
        raise I2CFormatError(f"answer of {len(raw) - 1} bytes, its length byte says {size}")
    return raw[ANSWER_HEADER_SIZE : ANSWER_HEADER_SIZE + size]


def forward(body: bytes) -> bytes:
    """The FORWARD write of a request's frame body."""
    if len(body) > MAX_BODY:
        raise I2CFormatError(f"a frame body has at most {MAX_BODY} bytes, got {len(body)}")
    return bytes((Command.FORWARD,)) + body


def pack_pairs(command: Command, kind: DeviceKind | None, pairs: Sequence[tuple[int, int]]) -> bytes:
    """The CHECK or APPLY write of ``pairs`` for a device of ``kind`` (values packed as on the wire)."""
    if command not in (Command.CHECK, Command.APPLY):
        raise I2CFormatError(f"{command.name} carries no register pairs")
    if not 1 <= len(pairs) <= MAX_PAIRS:
        raise I2CFormatError(f"CHECK and APPLY carry 1..{MAX_PAIRS} pairs, got {len(pairs)}")
    out = bytearray((command, len(pairs)))
    for register, value in pairs:
        packer = _VALUE_SIGNED if wire_signed(kind, register) else _VALUE_UNSIGNED
        out.append(register)
        out += packer.pack(value)
    return bytes(out)


def unpack_pairs(kind: DeviceKind | None, data: bytes) -> list[tuple[int, int]]:
    """The pairs of a CHECK or APPLY write (``data`` after the command byte); I2CFormatError if malformed."""
    if not data:
        raise I2CFormatError("CHECK and APPLY start with their pair count")
    count = data[0]
    if not 1 <= count <= MAX_PAIRS or len(data) != 1 + count * REGISTER_VALUE_SIZE:
        raise I2CFormatError(f"{len(data) - 1} bytes for {count} pairs")
    pairs = []
    for at in range(1, len(data), REGISTER_VALUE_SIZE):
        register = data[at]
        unpacker = _VALUE_SIGNED if wire_signed(kind, register) else _VALUE_UNSIGNED
        pairs.append((register, unpacker.unpack_from(data, at + 1)[0]))
    return pairs


def write_result(issue: tuple[int, int] | None) -> bytes:
    """The answer of CHECK or APPLY: (code, register) of a refusal, or accepted."""
    code, register = (0, NO_REGISTER) if issue is None else (int(issue[0]), issue[1])
    return bytes((WRITE_RESULT_SIZE, code, register))


def read_write_result(raw: bytes) -> tuple[int, int] | None:
    """(code, register) from a CHECK or APPLY answer, or None when accepted."""
    data = answer_data(raw)
    if len(data) != WRITE_RESULT_SIZE:
        raise I2CFormatError(f"a write result has {WRITE_RESULT_SIZE} bytes, got {len(data)}")
    return None if data[0] == 0 else (data[0], data[1])


def sample_answer(
    board: int, position: int, force: int, pwm: int, setpoint: int, mode: int, status: int, faults: int
) -> bytes:
    """The answer to SAMPLE: length, then the board-sample as Telemetry carries it."""
    return bytes((BOARD_SAMPLE_SIZE,)) + _SAMPLE.pack(
        board, position, force, pwm, setpoint, mode, status, faults
    )


def lateness_call(last_us: int, max_us: int, overrun: bool) -> bytes:
    """The LATENESS general call (microseconds clamped to u32)."""
    clamp = lambda v: 0 if v < 0 else _U32_MAX if v > _U32_MAX else v  # noqa: E731
    return _LATENESS.pack(Command.LATENESS, clamp(last_us), clamp(max_us), 1 if overrun else 0)


def read_lateness(data: bytes) -> tuple[int, int, bool]:
    """(last_us, max_us, overrun) of a LATENESS general call."""
    if len(data) != LATENESS_SIZE:
        raise I2CFormatError(f"LATENESS has {LATENESS_SIZE} bytes, got {len(data)}")
    _, last_us, max_us, overrun = _LATENESS.unpack(data)
    return last_us, max_us, overrun != 0


def commands() -> Iterable[Command]:
    """Every command, in code order."""
    return sorted(Command)
