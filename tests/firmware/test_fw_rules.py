"""The board's write rules: each refusal's code and register, and the order in which they are checked."""

from __future__ import annotations

import pytest

from emulator.firmware.board import Board
from emulator.firmware.rules import REGISTER_RULES, WRITE_RULES
from emulator.plant import make_plant
from protocol.constants import ErrorCode, ExcitationKind, FaultBit, Mode
from protocol.registers import by_name

ADDRESS = 0x10


def a(name: str) -> int:
    return by_name(name).address


def running_board() -> Board:
    board = Board(ADDRESS, registers={"WATCHDOG_MS": 0, "FORCE_LIMIT": 0})
    board.write([(a("PWM_OPEN_LOOP"), 0), (a("MODE"), Mode.OPEN_LOOP)])
    board.tick(make_plant("linear"))
    assert board.mode == Mode.OPEN_LOOP
    return board


def test_each_rule_is_one_declared_function_with_a_doc() -> None:
    for rule in (*REGISTER_RULES, *WRITE_RULES):
        assert callable(rule) and rule.__doc__


def test_register_checks_run_pair_by_pair_in_the_order_of_the_write() -> None:
    """An idle-only register written while running is refused where it stands in the write: before a later
    pair's range error, after an earlier one's."""
    board = running_board()
    kc1, limit = a("POSITION_KC1"), a("PWM_LIMIT")
    assert board.check_write([(kc1, 0), (limit, 256)]) == (ErrorCode.WRONG_MODE, kc1)
    assert board.check_write([(limit, 256), (kc1, 0)]) == (ErrorCode.OUT_OF_RANGE, limit)
    assert board.check_write([(limit, 9), (kc1, 0)]) == (ErrorCode.WRONG_MODE, kc1)
    assert board.check_write([(a("CONTROL_LAW"), 0)]) == (ErrorCode.WRONG_MODE, a("CONTROL_LAW"))
    # a register rule comes before every whole-write rule
    assert board.check_write([(a("SOFT_MIN"), 20_000), (a("SOFT_MAX"), 0), (kc1, 0)]) == (
        ErrorCode.WRONG_MODE,
        kc1,
    )


@pytest.mark.parametrize(
    ("pairs", "named"),
    [
        ([("SOFT_MIN", 15_000), ("SOFT_MAX", 10_000)], "SOFT_MIN"),
        ([("SOFT_MIN", 19_900)], "SOFT_MIN"),
        ([("SOFT_MAX", 100)], "SOFT_MAX"),
        ([("SQUARE_PERIOD", 10), ("SQUARE_HIGH_TICKS", 10)], "SQUARE_HIGH_TICKS"),
        ([("SQUARE_HIGH_TICKS", 400)], "SQUARE_HIGH_TICKS"),
        ([("SQUARE_HIGH_TICKS", 300), ("SQUARE_PERIOD", 200)], "SQUARE_HIGH_TICKS"),
        ([("POSITION_KNEE_COMMAND", 180)], "POSITION_KNEE_COMMAND"),
        (
            [("POSITION_KNEE_COMMAND", 180), ("POSITION_KNEE_PWM", 20), ("PWM_DEADZONE", 41)],
            "POSITION_KNEE_PWM",
        ),
        ([("PWM_DEADZONE", 41), ("POSITION_KNEE_COMMAND", 180)], "POSITION_KNEE_COMMAND"),
    ],
)
def test_cross_register_refusals_name_the_register_written(pairs, named) -> None:
    board = Board(ADDRESS)
    write = [(a(name), value) for name, value in pairs]
    assert board.write(write) == (ErrorCode.BAD_VALUE, a(named))


def test_a_period_shortened_below_the_high_ticks_names_the_period() -> None:
    board = Board(ADDRESS, registers={"SQUARE_HIGH_TICKS": 300})
    assert board.write([(a("SQUARE_PERIOD"), 300)]) == (ErrorCode.BAD_VALUE, a("SQUARE_PERIOD"))
    board = Board(
        ADDRESS, registers={"PWM_DEADZONE": 30, "POSITION_KNEE_COMMAND": 100, "POSITION_KNEE_PWM": 60}
    )
    assert board.write([(a("PWM_DEADZONE"), 60)]) == (ErrorCode.BAD_VALUE, a("PWM_DEADZONE"))


def test_faults_refuse_active_modes_unless_the_same_write_clears_them() -> None:
    board = Board(ADDRESS)
    board.faults = int(FaultBit.FORCE_LIMIT | FaultBit.OVERRUN)
    mode, clear = a("MODE"), a("CLEAR_FAULTS")
    assert board.check_write([(mode, Mode.FORCE)]) == (ErrorCode.FAULT_ACTIVE, mode)
    assert board.check_write([(clear, int(FaultBit.OVERRUN)), (mode, Mode.FORCE)]) == (
        ErrorCode.FAULT_ACTIVE,
        mode,
    )
    assert board.check_write([(mode, Mode.FORCE), (clear, int(FaultBit.FORCE_LIMIT))]) is None
    assert board.check_write([(mode, Mode.IDLE)]) is None
    board.faults = int(FaultBit.OVERRUN)  # a warning only
    assert board.check_write([(mode, Mode.FORCE)]) is None


def test_the_prbs_seed_is_checked_on_entering_the_prbs_excitation_only() -> None:
    regs = {"PRBS_BITS": 4, "PRBS_SEED": 0x30, "WATCHDOG_MS": 0, "FORCE_LIMIT": 0}
    board = Board(ADDRESS, registers=regs)
    mode, seed = a("MODE"), a("PRBS_SEED")
    assert board.check_write([(mode, Mode.EXCITATION)]) == (ErrorCode.BAD_VALUE, seed)
    assert board.check_write([(a("PRBS_BITS"), 5), (mode, Mode.EXCITATION)]) is None
    assert board.check_write([(a("EXC_KIND"), ExcitationKind.SQUARE), (mode, Mode.EXCITATION)]) is None
    # a fault is reported first
    board.faults = int(FaultBit.WATCHDOG)
    assert board.check_write([(mode, Mode.EXCITATION)]) == (ErrorCode.FAULT_ACTIVE, mode)
