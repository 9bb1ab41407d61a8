"""The square generator's SQUARE_HIGH_TICKS: an asymmetric duty with exact tick timing, range-checked."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.firmware.board import Board
from emulator.firmware.excitation import SquareGenerator
from emulator.plant import make_plant
from emulator.plant.presets import PREVIOUS_DEFAULT, load_preset
from protocol.constants import ErrorCode, ExcitationKind, Mode
from protocol.messages import ErrorReply, WriteRequest
from protocol.registers import by_name

PRESET = load_preset(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about a
mechanism (the firmware's or the workflow's), not about how close the default plant comes to the paper,
which docs/plant.md and the campaign's report measure."""

ADDRESS = 0x10


def a(name: str) -> int:
    return by_name(name).address


def run(board: Board, plant, ticks: int) -> list[int]:
    duties = []
    for _ in range(ticks):
        board.feed_watchdog()
        board.tick(plant)
        duties.append(board.pwm_applied)
    return duties


@settings(max_examples=60, deadline=None)
@given(period=st.integers(2, 300), data=st.data())
def test_high_ticks_gives_exactly_that_many_high_ticks_per_period(period: int, data: st.DataObject) -> None:
    high = data.draw(st.integers(1, period - 1))
    gen = SquareGenerator(period, 40, 7, high)
    pwm = [gen.next_pwm() for _ in range(3 * period)]
    assert pwm == ([47] * high + [-33] * (period - high)) * 3


@pytest.mark.parametrize("period", [2, 3, 40, 101])
def test_high_ticks_zero_is_the_symmetric_wave(period: int) -> None:
    symmetric = SquareGenerator(period, 50, 0, 0)
    pwm = [symmetric.next_pwm() for _ in range(2 * period)]
    longer_half = period - period // 2  # for odd periods the high half is one tick longer
    assert pwm == ([50] * longer_half + [-50] * (period // 2)) * 2
    default = SquareGenerator(period, 50, 0)
    assert [default.next_pwm() for _ in range(2 * period)] == pwm


@pytest.mark.parametrize("high", [40, 41, 1000])
def test_generator_refuses_high_ticks_not_below_the_period(high: int) -> None:
    with pytest.raises(ValueError, match="SQUARE_HIGH_TICKS"):
        SquareGenerator(40, 50, 0, high)


def test_board_runs_the_asymmetric_wave_tick_exactly_from_the_mode_entry() -> None:
    board = Board(ADDRESS, registers={"EXC_KIND": int(ExcitationKind.SQUARE), "FORCE_LIMIT": 0})
    plant = make_plant("linear")
    plant.set_clamped(True)
    run(board, plant, 5)
    writes = [(a("SQUARE_PERIOD"), 70), (a("SQUARE_HIGH_TICKS"), 31), (a("SQUARE_AMPLITUDE"), 255)]
    assert board.write([*writes, (a("MODE"), Mode.EXCITATION)]) is None
    assert run(board, plant, 280) == ([255] * 31 + [-255] * 39) * 4
    # re-entering the mode restarts at phase 0 with the registers of that moment
    board.write([(a("MODE"), Mode.IDLE)])
    run(board, plant, 3)
    board.write([(a("SQUARE_HIGH_TICKS"), 0), (a("MODE"), Mode.EXCITATION)])
    assert run(board, plant, 140) == ([255] * 35 + [-255] * 35) * 2


def test_board_refuses_high_ticks_not_below_the_period_and_changes_nothing() -> None:
    board = Board(ADDRESS, registers={"SQUARE_PERIOD": 50, "SQUARE_HIGH_TICKS": 20})
    high, period = a("SQUARE_HIGH_TICKS"), a("SQUARE_PERIOD")
    assert board.write([(high, 50)]) == (ErrorCode.BAD_VALUE, high)
    assert board.write([(high, 60), (a("SQUARE_AMPLITUDE"), 9)]) == (ErrorCode.BAD_VALUE, high)
    # shortening the period below the high time is refused too, naming the period
    assert board.write([(period, 20)]) == (ErrorCode.BAD_VALUE, period)
    assert board.write([(high, 1 << 16)]) == (ErrorCode.OUT_OF_RANGE, high)
    assert (board.read_raw(high), board.read_raw(period), board.read_raw(a("SQUARE_AMPLITUDE"))) == (
        20,
        50,
        100,
    )
    # both in one atomic write are checked together
    assert board.write([(period, 20), (high, 5)]) is None
    assert (board.read_raw(high), board.read_raw(period)) == (5, 20)
    reply = board.handle(WriteRequest(ADDRESS, 3, ((high, 20),)))
    assert isinstance(reply, ErrorReply) and reply.code == ErrorCode.BAD_VALUE and reply.register == high
    assert board.read_raw(high) == 5


def test_board_configuration_with_high_ticks_not_below_the_period_is_refused() -> None:
    with pytest.raises(ValueError, match="SQUARE_HIGH_TICKS"):
        Board(ADDRESS, registers={"SQUARE_PERIOD": 30, "SQUARE_HIGH_TICKS": 30})


def _drift_mm(high_ticks: int) -> float:
    """Rod travel over 8 periods of a +-255 wave of 70 ticks on the nonlinear plant, from mid stroke."""
    board = Board(ADDRESS, registers={"EXC_KIND": int(ExcitationKind.SQUARE), "WATCHDOG_MS": 0})
    plant = make_plant("nonlinear", PRESET, seed=3)
    board.write([(a("POSITION_SETPOINT"), 10_000), (a("MODE"), Mode.POSITION)])
    run(board, plant, 300)
    start = plant.position_mm
    setup = [(a("SQUARE_PERIOD"), 70), (a("SQUARE_HIGH_TICKS"), high_ticks), (a("SQUARE_AMPLITUDE"), 255)]
    board.write([*setup, (a("MODE"), Mode.EXCITATION)])
    run(board, plant, 1 + 8 * 70)
    return plant.position_mm - start


def test_balanced_high_ticks_keep_a_full_duty_wave_mid_stroke() -> None:
    """The rod extends faster than it retracts: the symmetric +-255 wave walks outwards, a high time of
    70 / (1 + 1.227) = 31 ticks (the balanced duty, docs/plant.md) keeps the rod near its start."""
    symmetric, balanced = _drift_mm(0), _drift_mm(31)
    assert symmetric > 20.0
    assert abs(balanced) < symmetric / 4
