"""Board.reset(): back to the power-up state (the fixture RESET), whatever the board went through."""

from __future__ import annotations

import enum

from emulator.firmware.board import Board
from emulator.plant import make_plant
from emulator.plant.presets import PREVIOUS_DEFAULT, load_preset
from protocol.constants import ExcitationKind, FaultBit, Mode
from protocol.register_map import ACTUATOR_REGISTERS
from protocol.registers import by_name
from protocol.values import to_raw

ADDRESS = 0x10
OVERRIDES = {"PWM_DEADZONE": 41, "WATCHDOG_MS": 100, "FORCE_LIMIT": 0}
CLOCK_OWNED = {by_name(name).address for name in ("TICK", "LAST_TICK_LATENESS_US", "MAX_TICK_LATENESS_US")}


PRESET = load_preset(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about a
mechanism (the firmware's or the workflow's), not about how close the default plant comes to the paper,
which docs/plant.md and the campaign's report measure."""


def a(name: str) -> int:
    return by_name(name).address


def state(obj: object, depth: int = 0) -> object:
    """Everything a firmware object holds, recursively through its slots, as comparable values."""
    if isinstance(obj, enum.Enum | int | float | str | bool | type(None)):
        return obj
    if isinstance(obj, bytes | bytearray):
        return bytes(obj)
    if isinstance(obj, tuple | list):
        return tuple(state(item, depth + 1) for item in obj)
    if isinstance(obj, dict):
        return tuple(sorted((k, state(v, depth + 1)) for k, v in obj.items()))
    assert depth < 12, f"unexpectedly deep firmware state at {type(obj).__name__}"
    if type(obj).__module__.startswith("protocol."):
        return obj  # table rows: immutable, compared as they are
    names = [n for cls in type(obj).__mro__ for n in getattr(cls, "__slots__", ())]
    assert names, f"{type(obj).__name__} keeps its state outside __slots__"
    return (type(obj).__name__, tuple((n, state(getattr(obj, n), depth + 1)) for n in sorted(set(names))))


def exercise(board: Board) -> None:
    """Every kind of state a board keeps: modes entered, gains and settings written, faults latched."""
    plant = make_plant("nonlinear", PRESET, seed=4)
    board.observe(plant)

    def run(mode: Mode, ticks: int) -> None:
        for _ in range(ticks):
            board.feed_watchdog()
            board.tick(plant)
            assert board.mode == mode

    board.write([(a("POSITION_KC1"), 700_000), (a("CONTROL_LAW"), 0), (a("FORCE_PWM_DITHER"), 1)])
    board.write([(a("POSITION_SETPOINT"), board.position_counts + 300), (a("MODE"), Mode.POSITION)])
    run(Mode.POSITION, 60)
    board.write([(a("MODE"), Mode.COMPLIANCE)])
    run(Mode.COMPLIANCE, 40)
    board.write([(a("FORCE_SETPOINT"), to_raw("FORCE_SETPOINT", 20.0)), (a("MODE"), Mode.FORCE)])
    run(Mode.FORCE, 40)
    board.write([(a("MODE"), Mode.IDLE)])
    board.write(
        [(a("EXC_KIND"), ExcitationKind.SQUARE), (a("SQUARE_PERIOD"), 30), (a("MODE"), Mode.EXCITATION)]
    )
    run(Mode.EXCITATION, 45)
    board.set_tick_lateness(15_000, 21_000, overrun=True)
    board.write([(a("PWM_OPEN_LOOP"), 255), (a("FORCE_LIMIT"), to_raw("FORCE_LIMIT", 30.0)), (a("MODE"), 1)])
    for _ in range(200):
        board.feed_watchdog()
        board.tick(plant)
    assert board.faults == FaultBit.FORCE_LIMIT | FaultBit.OVERRUN and board.mode == Mode.IDLE
    board.write([(a("SOFT_MAX"), 12_000), (a("KS"), 3000)])


def test_reset_returns_every_piece_of_state_to_power_up() -> None:
    fresh = Board(ADDRESS, registers=OVERRIDES)
    used = Board(ADDRESS, registers=OVERRIDES)
    exercise(used)
    ticks = used.tick_count
    lateness = [used.read_raw(x) for x in sorted(CLOCK_OWNED)]
    assert state(used) != state(fresh)
    used.reset()
    # the device clock's registers run on; everything else is as built
    assert used.tick_count == ticks and [used.read_raw(x) for x in sorted(CLOCK_OWNED)] == lateness
    fresh.tick_count = used.tick_count
    for address in CLOCK_OWNED - {a("TICK")}:
        fresh.regs.set_raw(address, used.regs.raw(address))
    for board in (fresh, used):
        board.read_raw(a("TICK"))  # a host read copies the live values (TICK among them) into the registers
    assert state(used) == state(fresh)


def test_after_reset_a_board_runs_exactly_as_a_new_one() -> None:
    fresh = Board(ADDRESS, registers=OVERRIDES)
    used = Board(ADDRESS, registers=OVERRIDES)
    exercise(used)
    used.reset()
    assert used.faults == 0 and used.mode == Mode.IDLE
    readable = [r.address for r in ACTUATOR_REGISTERS if r.readable and r.address not in CLOCK_OWNED]
    assert [used.read_raw(x) for x in readable] == [fresh.read_raw(x) for x in readable]
    assert used.identify(1) == fresh.identify(1)
    traces = []
    for board in (fresh, used):
        plant = make_plant("nonlinear", PRESET, seed=9)
        board.observe(plant)
        trace = []
        board.write([(a("POSITION_SETPOINT"), board.position_counts - 2000), (a("MODE"), Mode.POSITION)])
        for tick in range(150):
            if tick == 100:
                board.write([(a("MODE"), Mode.EXCITATION)])
            board.feed_watchdog()
            board.tick(plant)
            trace.append(tuple(board.sample()))
        traces.append(trace)
    assert traces[0] == traces[1]


def test_reset_keeps_the_identity_and_the_overrides() -> None:
    board = Board(ADDRESS, board_id=0x1234, registers={"PWM_LIMIT": 99})
    board.write([(a("PWM_LIMIT"), 10)])
    board.reset()
    assert board.read_raw(a("PWM_LIMIT")) == 99
    assert board.read_raw(a("BOARD_ID")) == 0x1234 and board.identify(0).board_id == 0x1234
