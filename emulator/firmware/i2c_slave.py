"""The actuator board's side of the I2C bus (``protocol.i2c``): the transactions the bridge sends it.

:func:`transfer` answers one transaction addressed to the board (FORWARD, FEED, SAMPLE, CHECK, APPLY) with
the bytes the bridge reads back; :func:`general_call` takes a general call (TICK, LATENESS, STOP) and tells
whether a control period is due now. The C firmware's ``firmware/src/pn_board_i2c.c`` is the same code.
A transaction that does not follow the format is answered with nothing (length 0), as a request whose
body fails its CRC: the board never acts on bytes it cannot trust.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from protocol import i2c
from protocol.codec import FrameError, decode_body, encode_body
from protocol.constants import REQUEST_TYPES, DeviceKind
from protocol.i2c import Command

if TYPE_CHECKING:
    from emulator.firmware.board import Board

_KIND = DeviceKind.ACTUATOR
_REQUESTS = frozenset(REQUEST_TYPES)


def transfer(board: Board, tx: bytes) -> bytes:
    """The answer to one transaction the bridge addressed to ``board`` (b"" for a command without one)."""
    if not tx:
        return b""  # the bus scan's probe: the address is acknowledged, nothing more
    command, data = tx[0], tx[1:]
    if command == Command.SAMPLE:
        return board.sample_answer()
    if command == Command.FEED:
        board.feed_watchdog()
        return b""
    if command == Command.FORWARD:
        request = decode_body(data, _REQUESTS)
        if isinstance(request, FrameError):
            return i2c.NOT_ANSWERED
        return i2c.answer(encode_body(board.handle(request)))  # type: ignore[arg-type]
    if command in (Command.CHECK, Command.APPLY):
        try:
            pairs = i2c.unpack_pairs(_KIND, data)
        except i2c.I2CFormatError:
            return i2c.NOT_ANSWERED
        issue = board.check_write(pairs) if command == Command.CHECK else board.write(pairs)
        return i2c.write_result(issue)
    return i2c.NOT_ANSWERED


def general_call(board: Board, data: bytes) -> bool:
    """Take one general call; True when it asks for a control period now (TICK)."""
    if not data:
        return False
    command = data[0]
    if command == Command.TICK:
        return True
    if command == Command.LATENESS:
        try:
            last_us, max_us, overrun = i2c.read_lateness(data)
        except i2c.I2CFormatError:
            return False
        board.set_tick_lateness(last_us, max_us, overrun)
    elif command == Command.STOP:
        board.safe_shutdown()
    return False
