"""A full gain-bank write through a bridge, as the bus-timing tests send it."""

from __future__ import annotations

from typing import Any

from protocol import i2c
from protocol.codec import Decoder, encode
from protocol.i2c import Command
from protocol.messages import ErrorReply, ReadReply, ReadRequest, WriteReply, WriteRequest
from protocol.registers import by_name

BANK = ("FORCE_A1", "FORCE_A2", "FORCE_A3", "FORCE_C1", "FORCE_C2", "FORCE_C3", "FORCE_KC1", "FORCE_KC2",
        "FORCE_KC3", "FORCE_PC", "FORCE_KOB1")  # fmt: skip
PATIENT_US = 1_000_000
"""The master's timeout for the reads around the write (they must not be what times out)."""


def _exchange(bridge: Any, request: object) -> object:
    bridge.receive_bytes(encode(request))
    (event,) = Decoder().feed(b"".join(bridge.take_outgoing()))
    return event


def gain_bank_write(bridge: Any, timeout_us: int = i2c.ANSWER_TIMEOUT_US) -> tuple[str, int, bool]:
    """Write a gain bank's 11 rows (each one count away from what the board holds) to board 0x10, the
    master waiting ``timeout_us`` for the answer: the reply's name (with the error code), the board's
    answer time to that FORWARD (us), and whether the board holds the new rows afterwards."""
    slot = bridge.bus._slots[0x10]
    registers = tuple(by_name(name).address for name in BANK)
    slot.timeout_us = PATIENT_US
    held = _exchange(bridge, ReadRequest(0x10, 1, registers))
    assert isinstance(held, ReadReply), held
    new = tuple((v.register, v.value + 1) for v in held.values)
    slot.timeout_us = timeout_us
    slot.worst_answer_us.clear()
    reply = _exchange(bridge, WriteRequest(0x10, 2, new))
    took_us = slot.worst_answer_us[Command.FORWARD]
    name = type(reply).__name__ + (f" {reply.code.name}" if isinstance(reply, ErrorReply) else "")
    slot.timeout_us = PATIENT_US
    after = _exchange(bridge, ReadRequest(0x10, 3, registers))
    slot.timeout_us = i2c.ANSWER_TIMEOUT_US
    assert isinstance(after, ReadReply), after
    assert isinstance(reply, WriteReply | ErrorReply)
    return name, took_us, tuple((v.register, v.value) for v in after.values) == new
