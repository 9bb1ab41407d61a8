"""The actuator board's write rules: what it refuses beyond each register's own access and range.

A host write is atomic: every pair is checked, then all are stored, or (with the first refusal as the
ErrorReply's code and register) none. The checks run in this order:

1. per pair, in the order of the write: the register table's own checks (unknown, read-only, out of
   range, repeated in the write: :meth:`emulator.firmware.registers.RegisterFile.check_pair`), then each
   rule of :data:`REGISTER_RULES` on that register;
2. on the write as a whole, each rule of :data:`WRITE_RULES` in turn, against the values the registers
   would hold after it (:class:`PendingWrite`).

Each rule is one function returning None (fine) or the refusal. To add one, write the function and list it
in the tuple; the order of the tuples is the order of the checks, so it decides which refusal a write that
breaks two rules gets.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Final

from emulator.firmware.actuation import knee_valid
from emulator.firmware.excitation import prbs_seed_valid, square_valid
from emulator.firmware.registers import RegisterFile, RegisterIssue
from emulator.firmware.safety import BLOCKING_FAULTS
from protocol.constants import DeviceKind, ErrorCode, ExcitationKind, Mode
from protocol.register_model import Register
from protocol.registers import by_name

_KIND = DeviceKind.ACTUATOR


class PendingWrite:
    """One write seen whole, before anything is stored: the values it writes and, for every other
    register, the value it holds now; with the board's mode and latched faults."""

    __slots__ = ("_new", "_regs", "faults", "mode")

    def __init__(self, regs: RegisterFile, pairs: Sequence[tuple[int, int]], mode: int, faults: int) -> None:
        self._regs = regs
        self._new = dict(pairs)
        self.mode = mode
        self.faults = faults

    def writes(self, name: str) -> bool:
        """Whether the write carries the register ``name``."""
        return by_name(name, _KIND).address in self._new

    def written(self, name: str, default: int = 0) -> int:
        """The value the write carries for ``name``, or ``default`` if it carries none."""
        return self._new.get(by_name(name, _KIND).address, default)

    def value(self, name: str) -> int:
        """The raw value ``name`` would hold after the write."""
        address = by_name(name, _KIND).address
        return self._new.get(address, self._regs.raw(address))

    @staticmethod
    def refuse(code: ErrorCode, name: str) -> RegisterIssue:
        """The refusal ``code`` naming the register ``name``."""
        return code, by_name(name, _KIND).address


RegisterRule = Callable[[Register, int], ErrorCode | None]
"""Checks one register of a write against the board's mode; returns the refusal code or None."""
WriteRule = Callable[[PendingWrite], RegisterIssue | None]
"""Checks a write as a whole; returns the refusal (code, register) or None."""


# -- per register ---------------------------------------------------------------------------------------
def idle_only(reg: Register, mode: int) -> ErrorCode | None:
    """A register the table marks ``idle_only`` (the gain banks, CONTROL_LAW) is written only while the
    board is idle: a bank spans two WriteRequests, and a running controller must never see half of one,
    nor its law change under it."""
    if reg.idle_only and mode != Mode.IDLE:
        return ErrorCode.WRONG_MODE
    return None


# -- on the whole write ---------------------------------------------------------------------------------
def soft_limits_ordered(write: PendingWrite) -> RegisterIssue | None:
    """SOFT_MIN <= SOFT_MAX; BAD_VALUE names SOFT_MIN if the write carries it, else SOFT_MAX."""
    if not (write.writes("SOFT_MIN") or write.writes("SOFT_MAX")):
        return None
    if write.value("SOFT_MIN") <= write.value("SOFT_MAX"):
        return None
    return write.refuse(ErrorCode.BAD_VALUE, "SOFT_MIN" if write.writes("SOFT_MIN") else "SOFT_MAX")


def square_wave_has_both_levels(write: PendingWrite) -> RegisterIssue | None:
    """SQUARE_HIGH_TICKS < SQUARE_PERIOD (0 = half); BAD_VALUE names SQUARE_HIGH_TICKS if the write carries
    it, else SQUARE_PERIOD."""
    if not (write.writes("SQUARE_PERIOD") or write.writes("SQUARE_HIGH_TICKS")):
        return None
    if square_valid(write.value("SQUARE_PERIOD"), write.value("SQUARE_HIGH_TICKS")):
        return None
    high_written = write.writes("SQUARE_HIGH_TICKS")
    return write.refuse(ErrorCode.BAD_VALUE, "SQUARE_HIGH_TICKS" if high_written else "SQUARE_PERIOD")


_KNEE: Final = ("POSITION_KNEE_PWM", "POSITION_KNEE_COMMAND", "PWM_DEADZONE")
"""The registers of the position valve characteristic, in the order a refusal names the one written."""


def knee_is_a_characteristic(write: PendingWrite) -> RegisterIssue | None:
    """The position knee is off (POSITION_KNEE_COMMAND 0) or inside (PWM_DEADZONE, 255), so the valve map is
    continuous and increasing (:func:`emulator.firmware.actuation.knee_valid`); BAD_VALUE names the first
    of POSITION_KNEE_PWM, POSITION_KNEE_COMMAND, PWM_DEADZONE the write carries."""
    written = [name for name in _KNEE if write.writes(name)]
    if not written:
        return None
    if knee_valid(
        write.value("PWM_DEADZONE"), write.value("POSITION_KNEE_COMMAND"), write.value("POSITION_KNEE_PWM")
    ):
        return None
    return write.refuse(ErrorCode.BAD_VALUE, written[0])


def _enters_active_mode(write: PendingWrite) -> bool:
    """The write asks for an active mode other than the one running (re-writing the running mode, or idle,
    changes nothing the rules below guard)."""
    if not write.writes("MODE"):
        return False
    mode = write.written("MODE")
    return mode != write.mode and mode != Mode.IDLE


def no_active_mode_while_faulted(write: PendingWrite) -> RegisterIssue | None:
    """An active mode is refused (FAULT_ACTIVE on MODE) while a blocking fault is latched, counting the
    faults the same write clears through CLEAR_FAULTS as cleared."""
    if _enters_active_mode(write) and write.faults & BLOCKING_FAULTS & ~write.written("CLEAR_FAULTS"):
        return write.refuse(ErrorCode.FAULT_ACTIVE, "MODE")
    return None


def prbs_seed_starts_the_lfsr(write: PendingWrite) -> RegisterIssue | None:
    """Entering the PRBS excitation needs a seed that is nonzero in the low PRBS_BITS bits (the all-zero
    LFSR state never leaves itself); BAD_VALUE names PRBS_SEED."""
    if not _enters_active_mode(write) or write.written("MODE") != Mode.EXCITATION:
        return None
    if write.value("EXC_KIND") != ExcitationKind.PRBS:
        return None
    if prbs_seed_valid(write.value("PRBS_SEED"), write.value("PRBS_BITS")):
        return None
    return write.refuse(ErrorCode.BAD_VALUE, "PRBS_SEED")


REGISTER_RULES: Final[tuple[RegisterRule, ...]] = (idle_only,)
"""Checked on each register of a write, after the table's own checks of that register."""

WRITE_RULES: Final[tuple[WriteRule, ...]] = (
    soft_limits_ordered,
    square_wave_has_both_levels,
    knee_is_a_characteristic,
    no_active_mode_while_faulted,
    prbs_seed_starts_the_lfsr,
)
"""Checked on the whole write, in this order, once every register has passed."""


def check_write(
    regs: RegisterFile, pairs: Sequence[tuple[int, int]], mode: int, faults: int
) -> RegisterIssue | None:
    """The first refusal of the write (see the module doc for the order), or None; changes nothing."""
    seen: set[int] = set()
    for address, value in pairs:
        issue = regs.check_pair(address, value, seen)
        if issue is not None:
            return issue
        reg = regs.register(address)
        assert reg is not None  # check_pair refuses an address without a register
        for register_rule in REGISTER_RULES:
            code = register_rule(reg, mode)
            if code is not None:
                return code, address
    write = PendingWrite(regs, pairs, mode, faults)
    for write_rule in WRITE_RULES:
        issue = write_rule(write)
        if issue is not None:
            return issue
    return None
