"""``python3 -m protocol.selfcheck``: verify the protocol implementation end to end and print a summary.

Checks: the CRC catalogue value with all three CRC implementations, every test vector (encoder bytes and
decoder message), a round trip of each message type through one Decoder fed byte by byte with garbage in
between, the frame limits of the largest messages, and the register table invariants. Exits 0 when all
pass, 1 on any mismatch (each printed).
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from protocol.codec import Decoder, FrameError, encode
from protocol.constants import (
    CRC_CHECK,
    CRC_CHECK_INPUT,
    CRC_NAME,
    MAX_READ_REGISTERS,
    MAX_SYNC_ENTRIES,
    MAX_TELEMETRY_SAMPLES,
    MAX_WIRE_FRAME,
    MAX_WRITE_REGISTERS,
    DeviceKind,
)
from protocol.crc import crc16, crc16_bitwise, crc16_table
from protocol.messages import BoardSample, ReadReply, SyncWrite, Telemetry, WriteRequest
from protocol.register_map import REGISTER_TABLES
from protocol.registers import check_raw
from protocol.vectors import VECTORS
from protocol.version import PROTOCOL_VERSION

GARBAGE = b"\x13\x37\xff\x00\x42\x00"


def _check_crc() -> list[str]:
    results = {f.__name__: f(CRC_CHECK_INPUT) for f in (crc16, crc16_table, crc16_bitwise)}
    return [f"{name}(123456789) = {value:#06x}, expected {CRC_CHECK:#06x}"
            for name, value in results.items() if value != CRC_CHECK]  # fmt: skip


def _check_vectors() -> list[str]:
    problems = []
    for vector in VECTORS:
        wire = encode(vector.message)
        if wire != vector.wire:
            problems.append(f"vector {vector.name}: encoder gives {wire.hex()}, expected {vector.wire_hex}")
        events = Decoder().feed(vector.wire)
        if events != [vector.message]:
            problems.append(f"vector {vector.name}: decoder gives {events!r}")
    return problems


def _largest_messages() -> list[object]:
    sample = BoardSample(0x10, 20_000, -1024, -255, 20_000, 5, 0xFF, 0xFF)
    return [
        WriteRequest(0x10, 0xFF, [(0x40 + i, -(2**31)) for i in range(MAX_WRITE_REGISTERS)]),
        ReadReply(0x10, 0xFF, [(0x40 + i, 2**31 - 1) for i in range(MAX_READ_REGISTERS)]),
        SyncWrite(0x00, 0xFF, 2**32 - 1, [(0x10 + i, 0x13, 0) for i in range(MAX_SYNC_ENTRIES)]),
        Telemetry(0x01, 0xFF, 2**32 - 1, [sample] * MAX_TELEMETRY_SAMPLES),
    ]


def _check_stream() -> list[str]:
    """All vectors and the largest messages in one stream, byte by byte, garbage before each frame."""
    messages = [v.message for v in VECTORS] + _largest_messages()
    problems = []
    for message in messages[-4:]:
        size = len(encode(message))  # type: ignore[arg-type]
        if size > MAX_WIRE_FRAME:
            problems.append(f"{type(message).__name__} takes {size} bytes, limit {MAX_WIRE_FRAME}")
    stream = b"".join(GARBAGE + encode(m) for m in messages)  # type: ignore[arg-type]
    decoder = Decoder()
    events = [event for i in range(len(stream)) for event in decoder.feed(stream[i : i + 1])]
    decoded = [e for e in events if not isinstance(e, FrameError)]
    if decoded != messages:
        problems.append(f"stream round trip: {len(decoded)} of {len(messages)} messages came back intact")
    expected_errors = len(messages) * GARBAGE.count(0)  # each garbage run holds two bad frames
    if decoder.stats.total_errors != expected_errors:
        problems.append(f"expected {expected_errors} garbage frames, got {dict(decoder.stats.errors)}")
    return problems


def _check_registers() -> list[str]:
    return [f"{reg.name}: default {reg.default} fails its own range check"
            for table in REGISTER_TABLES.values() for reg in table
            if check_raw(reg, reg.default) is not None]  # fmt: skip


CHECKS: tuple[tuple[str, Callable[[], list[str]]], ...] = (
    (f"{CRC_NAME} check value, 3 implementations", _check_crc),
    (f"{len(VECTORS)} test vectors (encode and decode)", _check_vectors),
    ("byte-by-byte stream with garbage, largest frames within 64 bytes", _check_stream),
    ("register table defaults within their ranges", _check_registers),
)


def main(argv: Sequence[str] | None = None) -> int:
    """Run every check, print a summary; 0 if all pass."""
    del argv
    counts = ", ".join(f"{len(REGISTER_TABLES[kind])} {kind.name.lower()}" for kind in DeviceKind)
    print(f"pneumo-hil protocol {PROTOCOL_VERSION[0]}.{PROTOCOL_VERSION[1]} self-check (registers: {counts})")
    failed = 0
    for title, check in CHECKS:
        problems = check()
        print(f"  [{'ok' if not problems else 'FAIL'}] {title}")
        for problem in problems:
            print(f"         {problem}")
        failed += bool(problems)
    print("all checks passed" if not failed else f"{failed} check(s) FAILED")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
