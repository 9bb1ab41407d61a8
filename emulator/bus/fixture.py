"""The simulation-only fixture device at FIXTURE_ADDRESS (0x7E): the lab's hands. Absent on real hardware.

Registers (protocol's FIXTURE table): TARGET_BOARD selects the actuator board the fixture acts on; PAYLOAD_G,
CLAMP and SUPPLY_KPA are that board's payload (grams), rod clamp and absolute supply pressure, applied to its
plant at once (effective from the plant's next step). They are remembered per board: selecting another
TARGET_BOARD shows that board's values. MOUNTING reads how that board's cylinder is mounted (the plant's
mounting: a mass hung on a horizontal rod deflects nothing, so the bench refuses the mass experiment there).
Writing RESET = 1 is the one reset of docs/architecture.md: that board's plant back to rest, its
construction state (noise re-seeded, so it replays the same input bit for bit); its board reset as at
power-up, which restores the board's saved (non-volatile) configuration and clears the volatile state
(every other register to its default, idle, faults cleared, controllers at rest, sensors read again:
:meth:`emulator.firmware.board.Board.reset`); and the fixture's settings for it to their defaults: every
experiment starts from the same state without restarting the emulator, on the board's own configuration.
LINK_DROP_PPM, LINK_BER_PPM and LINK_LATENCY_US are stored for the
endpoint, which applies them to the host link (:attr:`FixtureDevice.link_faults`).

Nothing is applied at start: the registers show the defaults (no payload, rod free, 700 kPa - the default
parameter set's supply), and a plant built with another supply runs on it until SUPPLY_KPA is written.

A write is atomic like a board's: every pair is checked (access and range by the register file; a
TARGET_BOARD with no board behind it -> NO_SUCH_BOARD; a supply pressure not above atmosphere ->
BAD_VALUE, since the plant would refuse it) before anything is applied; pairs then apply in order, so
``TARGET_BOARD`` followed by ``PAYLOAD_G`` in one write hangs the payload on the newly selected board.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from emulator.firmware.registers import RegisterFile, RegisterIssue
from emulator.plant.base import Plant
from emulator.plant.flow import ATMOSPHERE_PA
from protocol import i2c
from protocol.codec import FrameError, decode_body, encode_body
from protocol.constants import FIXTURE_ADDRESS, REQUEST_TYPES, DeviceKind, ErrorCode, FirmwareTarget
from protocol.firmware import BOARD_ID_BASE, FIXTURE_CAPABILITIES
from protocol.i2c import Command
from protocol.messages import (
    ErrorReply,
    IdentifyReply,
    IdentifyRequest,
    ReadReply,
    ReadRequest,
    WriteReply,
    WriteRequest,
)
from protocol.registers import by_name

_KIND = DeviceKind.FIXTURE


def _address(name: str) -> int:
    return by_name(name, _KIND).address


R_TICK = _address("TICK")
R_TARGET_BOARD = _address("TARGET_BOARD")
R_PAYLOAD_G = _address("PAYLOAD_G")
R_CLAMP = _address("CLAMP")
R_SUPPLY_KPA = _address("SUPPLY_KPA")
R_LINK_DROP_PPM = _address("LINK_DROP_PPM")
R_LINK_BER_PPM = _address("LINK_BER_PPM")
R_LINK_LATENCY_US = _address("LINK_LATENCY_US")
R_MOUNTING = _address("MOUNTING")
R_RESET = _address("RESET")

_PAYLOAD_KG_PER_COUNT = by_name("PAYLOAD_G", _KIND).scale
_DEFAULT_PAYLOAD_G = by_name("PAYLOAD_G", _KIND).default
_DEFAULT_CLAMP = by_name("CLAMP", _KIND).default
_DEFAULT_SUPPLY_KPA = by_name("SUPPLY_KPA", _KIND).default
_PA_PER_KPA = 1000.0
_U32_MASK = 0xFFFF_FFFF


class ResettableBoard(Protocol):
    """What RESET needs of a board: reset (its saved store restored, the volatile state cleared), then its
    sensors read from the plant."""

    def reset(self) -> None: ...

    def observe(self, plant: Plant) -> None: ...


@dataclass(slots=True)
class _BoardFixture:
    """The fixture's settings for one board (raw register values)."""

    payload_g: int
    clamp: int
    supply_kpa: int


class FixtureDevice:
    """The fixture device serving ``plants`` (board address -> that board's plant) and, for RESET,
    ``boards`` (board address -> the board driving that plant; None: RESET resets the plant alone)."""

    __slots__ = ("_boards", "_per_board", "_plants", "address", "regs", "tick_count")

    # The fixture sits on the I2C bus like a board (protocol.i2c): FORWARD, CHECK and APPLY; it counts the
    # TICK general calls as its TICK register. It has no watchdog and streams nothing.

    def __init__(
        self,
        plants: Mapping[int, Plant],
        *,
        boards: Mapping[int, ResettableBoard] | None = None,
        address: int = FIXTURE_ADDRESS,
        build: int = 0,
    ) -> None:
        self.address = address
        self._plants = dict(plants)
        self._boards = dict(boards or {})
        self.regs = RegisterFile(_KIND)
        self.regs.set_identity(BOARD_ID_BASE + address, FIXTURE_CAPABILITIES, FirmwareTarget.PYTHON, build)
        self._per_board = {board: self._defaults() for board in self._plants}
        if self._plants and self.regs.raw(R_TARGET_BOARD) not in self._plants:
            self.regs.set_raw(R_TARGET_BOARD, min(self._plants))
        self._show_mounting()
        self.tick_count = 0

    @staticmethod
    def _defaults() -> _BoardFixture:
        return _BoardFixture(_DEFAULT_PAYLOAD_G, _DEFAULT_CLAMP, _DEFAULT_SUPPLY_KPA)

    def _show_mounting(self) -> None:
        plant = self._plants.get(self.regs.raw(R_TARGET_BOARD))
        if plant is not None:
            self.regs.set_raw(R_MOUNTING, int(plant.mounting))

    @property
    def link_faults(self) -> tuple[int, int, int]:
        """(LINK_DROP_PPM, LINK_BER_PPM, LINK_LATENCY_US) for the endpoint to apply."""
        regs = self.regs
        return regs.raw(R_LINK_DROP_PPM), regs.raw(R_LINK_BER_PPM), regs.raw(R_LINK_LATENCY_US)

    def settings(self, board: int) -> tuple[float, bool, float]:
        """(payload kg, clamped, supply Pa) the fixture applied to ``board``'s plant."""
        fixture = self._per_board[board]
        payload_kg = fixture.payload_g * _PAYLOAD_KG_PER_COUNT
        return payload_kg, bool(fixture.clamp), fixture.supply_kpa * _PA_PER_KPA

    # -- requests ---------------------------------------------------------------------------------------
    def handle(
        self, request: IdentifyRequest | ReadRequest | WriteRequest
    ) -> IdentifyReply | ReadReply | WriteReply | ErrorReply:
        """Answer one host request addressed to the fixture."""
        if isinstance(request, ReadRequest):
            issue = self.regs.check_read(request.registers)
            if issue is not None:
                return ErrorReply(self.address, request.seq, issue[0], issue[1])
            self.regs.set_raw(R_TICK, self.tick_count & _U32_MASK)
            return ReadReply(self.address, request.seq, self.regs.read(request.registers))
        if isinstance(request, WriteRequest):
            issue = self.check_write(request.writes)
            if issue is not None:
                code, register = issue
                board = self.address
                if code is ErrorCode.NO_SUCH_BOARD:
                    board = next((v for r, v in request.writes if r == R_TARGET_BOARD), board)
                return ErrorReply(self.address, request.seq, code, register, board)
            self.write(request.writes)
            return WriteReply(self.address, request.seq, self.tick_count & _U32_MASK)
        if isinstance(request, IdentifyRequest):
            return self.regs.identify_reply(self.address, request.seq)
        return ErrorReply(self.address, getattr(request, "seq", 0), ErrorCode.UNKNOWN_MESSAGE)

    def i2c_transfer(self, tx: bytes) -> bytes:
        """Answer one I2C transaction the bridge addressed to the fixture."""
        if not tx:
            return b""
        command, data = tx[0], tx[1:]
        if command == Command.FORWARD:
            request = decode_body(data, REQUEST_TYPES)
            if isinstance(request, FrameError):
                return i2c.NOT_ANSWERED
            return i2c.answer(encode_body(self.handle(request)))  # type: ignore[arg-type]
        if command in (Command.CHECK, Command.APPLY):
            try:
                pairs = i2c.unpack_pairs(_KIND, data)
            except i2c.I2CFormatError:
                return i2c.NOT_ANSWERED
            issue = self.check_write(pairs) if command == Command.CHECK else self.write(pairs)
            return i2c.write_result(issue)
        return i2c.NOT_ANSWERED

    def i2c_general_call(self, data: bytes) -> None:
        """Count the TICK general calls (the fixture's TICK register)."""
        if data and data[0] == Command.TICK:
            self.tick_count += 1

    def check_write(self, pairs: Sequence[tuple[int, int]]) -> RegisterIssue | None:
        """Why the write would be refused (code, register), or None; changes nothing."""
        issue = self.regs.check_write(pairs, idle=True)
        if issue is not None:
            return issue
        for register, value in pairs:
            if register == R_TARGET_BOARD and value not in self._plants:
                return ErrorCode.NO_SUCH_BOARD, register
            if register == R_SUPPLY_KPA and value * _PA_PER_KPA <= ATMOSPHERE_PA:
                return ErrorCode.BAD_VALUE, register
        if not self._plants and any(r in (R_PAYLOAD_G, R_CLAMP, R_SUPPLY_KPA, R_RESET) for r, _ in pairs):
            return ErrorCode.NO_SUCH_BOARD, R_TARGET_BOARD
        return None

    def write(self, pairs: Sequence[tuple[int, int]]) -> RegisterIssue | None:
        """Apply a write atomically (all pairs in order, or the refusal and nothing)."""
        issue = self.check_write(pairs)
        if issue is not None:
            return issue
        for register, value in pairs:
            self.regs.apply(((register, value),))
            if register == R_TARGET_BOARD:
                self._show_board(value)
            elif register == R_RESET:
                self._reset(self.regs.raw(R_TARGET_BOARD))
            elif register in (R_PAYLOAD_G, R_CLAMP, R_SUPPLY_KPA):
                board = self.regs.raw(R_TARGET_BOARD)
                fixture = self._per_board[board]
                fixture.payload_g = self.regs.raw(R_PAYLOAD_G)
                fixture.clamp = self.regs.raw(R_CLAMP)
                fixture.supply_kpa = self.regs.raw(R_SUPPLY_KPA)
                self._apply(board, register)
        return None

    def _show_board(self, board: int) -> None:
        fixture = self._per_board[board]
        self.regs.apply(
            ((R_PAYLOAD_G, fixture.payload_g), (R_CLAMP, fixture.clamp), (R_SUPPLY_KPA, fixture.supply_kpa))
        )
        self._show_mounting()

    def _reset(self, board: int) -> None:
        plant = self._plants[board]
        plant.reset()
        self._per_board[board] = self._defaults()
        self._show_board(board)
        target = self._boards.get(board)
        if target is not None:
            target.reset()
            target.observe(plant)

    def _apply(self, board: int, register: int) -> None:
        plant = self._plants[board]
        payload_kg, clamped, supply_pa = self.settings(board)
        if register == R_PAYLOAD_G:
            plant.set_payload_kg(payload_kg)
        elif register == R_CLAMP:
            plant.set_clamped(clamped)
        else:
            plant.set_supply_pa(supply_pa)
