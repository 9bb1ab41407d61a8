"""Position mode latches SOFT_LIMIT when the rod leaves [SOFT_MIN, SOFT_MAX] on either side, whatever the
duty: an overshoot past a soft limit is already being pushed back when the rod gets there, which the
outward-duty rule alone never saw (the paper step reached the end stop with no fault). Both firmwares, fed
the same encoder sequence tick by tick (no plant: the rod's path is scripted, so the test does not depend
on how far a plant overshoots)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import pytest
from helpers.processes import emulator_process

from bench.sync import SyncBoardClient
from emulator.cfirmware.board import CBoard
from emulator.firmware.board import Board
from protocol.constants import FaultBit, Mode
from protocol.registers import by_name

ADC_REST = 124  # about 0 N by eq (40): no force fault
SOFT_MIN, SOFT_MAX = by_name("SOFT_MIN").default, by_name("SOFT_MAX").default
STEP_COUNTS = 800  # below the encoder plausibility jump (1000 counts per tick)


def a(name: str) -> int:
    return by_name(name).address


FIRMWARES: dict[str, Callable[[], Board | CBoard]] = {
    "python": lambda: Board(0x10, registers={"WATCHDOG_MS": 0}),
    "c": lambda: CBoard(0x10, registers={"WATCHDOG_MS": 0}),
}


def tick(board: Board | CBoard, counts: int) -> int:
    if isinstance(board, CBoard):
        return int(board._fw_tick(board._state, counts, ADC_REST))
    return int(board.fw_tick(counts, ADC_REST))


def ramp(start: int, end: int) -> list[int]:
    step = STEP_COUNTS if end > start else -STEP_COUNTS
    return [*range(start, end, step), end]


def run(board: Board | CBoard, path: Sequence[int]) -> list[tuple[int, int, int]]:
    """(counts, duty, faults) per tick along the scripted encoder path."""
    out = []
    for counts in path:
        duty = tick(board, counts)
        out.append((counts, duty, board.faults))
    return out


def enter_position(board: Board | CBoard, counts: int, setpoint: int) -> None:
    tick(board, counts)
    assert board.write([(a("POSITION_SETPOINT"), setpoint), (a("MODE"), int(Mode.POSITION))]) is None


@pytest.mark.parametrize("firmware", FIRMWARES)
@pytest.mark.parametrize(
    ("setpoint", "beyond"), [(1_000, SOFT_MIN - 150), (19_000, SOFT_MAX + 150)], ids=["soft_min", "soft_max"]
)
def test_leaving_the_soft_stroke_latches_while_the_loop_pushes_back(
    firmware: str, setpoint: int, beyond: int
) -> None:
    board = FIRMWARES[firmware]()
    enter_position(board, setpoint, setpoint)
    trace = run(board, [setpoint] * 5 + ramp(setpoint, beyond))
    inside = [t for t in trace if SOFT_MIN <= t[0] <= SOFT_MAX]
    outside = [t for t in trace if not SOFT_MIN <= t[0] <= SOFT_MAX]
    assert all(f == 0 for _, _, f in inside), "a fault inside the soft stroke"
    counts, duty, faults = outside[0]
    assert faults & FaultBit.SOFT_LIMIT, f"outside at {counts} counts, no SOFT_LIMIT"
    assert board.mode == Mode.IDLE and duty == 0
    # the loop was pushing back towards the setpoint on the last tick inside: the old rule saw no violation
    last_inside_duty = inside[-1][1]
    assert (last_inside_duty > 0) if beyond < SOFT_MIN else (last_inside_duty < 0)


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_entered_outside_the_rod_is_brought_back_then_leaving_latches(firmware: str) -> None:
    board = FIRMWARES[firmware]()
    start = SOFT_MIN - 150  # e.g. sunk to the end stop while idle
    enter_position(board, start, 10_000)
    coming_back = run(board, [start, start, *ramp(start, SOFT_MIN + 600)])
    assert all(f == 0 for _, _, f in coming_back), "refused to bring the rod back into the stroke"
    assert all(d > 0 for _, d, _ in coming_back[1:]), "the loop did not drive the rod back in"
    leaving = run(board, ramp(SOFT_MIN + 600, start))
    assert any(f & FaultBit.SOFT_LIMIT for _, _, f in leaving)
    first = next(c for c, _, f in leaving if f)
    assert first < SOFT_MIN  # not before it left
    assert board.mode == Mode.IDLE


@pytest.mark.parametrize("firmware", FIRMWARES)
def test_open_loop_may_still_drive_back_from_beyond_a_soft_limit(firmware: str) -> None:
    # the other modes keep the outward-duty rule: a duty towards the stroke from beyond it is allowed
    board = FIRMWARES[firmware]()
    tick(board, SOFT_MIN - 100)
    assert board.write([(a("PWM_OPEN_LOOP"), 60), (a("MODE"), int(Mode.OPEN_LOOP))]) is None
    assert all(f == 0 for _, _, f in run(board, [SOFT_MIN - 100] * 3 + ramp(SOFT_MIN - 100, 5_000)))
    assert board.write([(a("PWM_OPEN_LOOP"), -60)]) is None
    trace = run(board, ramp(5_000, SOFT_MIN - 100))
    assert trace[-1][2] & FaultBit.SOFT_LIMIT and board.mode == Mode.IDLE


@pytest.mark.parametrize("firmware", FIRMWARES)
@pytest.mark.parametrize("side", ["SOFT_MIN", "SOFT_MAX"])
def test_over_the_wire_position_mode_latches_when_the_rod_is_outside_after_being_inside(
    firmware: str, side: str
) -> None:
    # an emulator as the bench starts it: the board holds 100 mm in position mode, then the soft limit is
    # moved past the rod (the rod is now outside while the loop pushes it back in)
    with emulator_process(("--firmware", firmware)) as info, SyncBoardClient(info["pty"]) as board:
        board.claim([0x10])
        board.configure_stream(1, [0x10])
        board.write(0x10, {"POSITION_SETPOINT": 100.0, "MODE": int(Mode.POSITION)})
        held = board.collect(0x10, 100)
        assert all(s.faults == 0 for s in held) and abs(held[-1].position_mm - 100.0) < 2.0
        board.write(0x10, {side: 110.0 if side == "SOFT_MIN" else 90.0})
        after = board.collect(0x10, 5)
        state = board.read(0x10, ["FAULTS", "MODE"])
        board.release()
    assert int(state["FAULTS"]) & FaultBit.SOFT_LIMIT and int(state["MODE"]) == Mode.IDLE
    assert any(s.faults & FaultBit.SOFT_LIMIT for s in after)
