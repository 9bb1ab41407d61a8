"""The tick builds nothing: no container, no object, in any mode, on a mode entry or a trip.

Two views of the same property. Every function the tick runs is recorded with a profiler while the board
goes through every mode, both laws' bumpless entries and every trip; none may be a constructor, call a
container type, or contain an instruction that builds a container, an iterator or a closure on any of its
paths. And measured: traced memory does not grow over thousands of ticks. Python floats (and large ints)
are the only objects a tick makes, as a C firmware's stack variables.
"""

from __future__ import annotations

import dis
import json
import subprocess
import sys
import types
from collections.abc import Callable

import pytest

from emulator.firmware.board import Board
from emulator.plant import make_plant
from emulator.plant.base import Plant
from emulator.plant.presets import PREVIOUS_DEFAULT, load_preset
from protocol.constants import ControlLaw, ExcitationKind, FaultBit, Mode
from protocol.registers import by_name
from protocol.values import to_raw

ADDRESS = 0x10
BUILDS = frozenset(
    {
        "BUILD_TUPLE",
        "BUILD_LIST",
        "BUILD_MAP",
        "BUILD_SET",
        "BUILD_CONST_KEY_MAP",
        "BUILD_SLICE",
        "LIST_APPEND",
        "LIST_EXTEND",
        "SET_ADD",
        "MAP_ADD",
        "DICT_UPDATE",
        "GET_ITER",
        "MAKE_FUNCTION",
    }
)
"""Instructions that make a container, an iterator or a function object."""
PRESET = load_preset(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about a
mechanism (the firmware's or the workflow's), not about how close the default plant comes to the paper,
which docs/plant.md and the campaign's report measure."""

SCALARS = (int, float, bool)


def a(name: str) -> int:
    return by_name(name).address


def drive(board: Board, plant: Plant, ticks: int, run: Callable[[], None] | None = None) -> None:
    """``ticks`` ticks: the plant outside, the firmware's tick (fw_tick) through ``run``'s profiler."""
    for _ in range(ticks):
        board.feed_watchdog()
        counts, adc = plant.position_counts, plant.force_count
        duty = board.fw_tick(counts, adc) if run is None else run_tick(board, counts, adc, run)
        plant.step(duty)


def run_tick(board: Board, counts: int, adc: int, profile: Callable[[], None]) -> float:
    profile()
    try:
        return board.fw_tick(counts, adc)
    finally:
        sys.setprofile(None)


def every_path(profile: Callable[[], None]) -> None:
    """Every mode, entered from another with both laws, and every safety trip."""
    for law in ControlLaw:
        regs = {"CONTROL_LAW": int(law), "PWM_DEADZONE": 41, "FORCE_PWM_DITHER": 1, "WATCHDOG_MS": 50}
        board = Board(ADDRESS, registers={**regs, "POSITION_KNEE_COMMAND": 180, "POSITION_KNEE_PWM": 86})
        plant = make_plant("nonlinear", PRESET, seed=2)
        board.observe(plant)
        drive(board, plant, 3, profile)
        steps = [
            [(a("PWM_OPEN_LOOP"), 60), (a("MODE"), Mode.OPEN_LOOP)],
            [(a("POSITION_SETPOINT"), board.position_counts + 400), (a("MODE"), Mode.POSITION)],
            [(a("FORCE_SETPOINT"), to_raw("FORCE_SETPOINT", 15.0)), (a("MODE"), Mode.FORCE)],
            [(a("MODE"), Mode.COMPLIANCE)],
            [(a("EXC_KIND"), ExcitationKind.SQUARE), (a("MODE"), Mode.EXCITATION)],
            [(a("MODE"), Mode.IDLE)],
            [(a("EXC_KIND"), ExcitationKind.PRBS), (a("MODE"), Mode.EXCITATION)],
        ]
        for pairs in steps:
            assert board.write(pairs) is None
            drive(board, plant, 25, profile)
        # trips: the watchdog (no frames), the force limit, a soft limit, a sensor fault
        board.write([(a("PWM_OPEN_LOOP"), 0), (a("MODE"), Mode.OPEN_LOOP)])
        for _ in range(8):
            run_tick(board, plant.position_counts, plant.force_count, profile)
        assert board.faults & FaultBit.WATCHDOG
        board.write([(a("CLEAR_FAULTS"), 0xFF), (a("FORCE_LIMIT"), 1), (a("MODE"), Mode.OPEN_LOOP)])
        drive(board, plant, 2, profile)
        assert board.faults & FaultBit.FORCE_LIMIT
        board.write([(a("CLEAR_FAULTS"), 0xFF), (a("FORCE_LIMIT"), 0), (a("SOFT_MAX"), 200)])
        board.write([(a("PWM_OPEN_LOOP"), 90), (a("MODE"), Mode.OPEN_LOOP)])
        drive(board, plant, 2, profile)
        assert board.faults & FaultBit.SOFT_LIMIT
        board.write([(a("CLEAR_FAULTS"), 0xFF), (a("SOFT_MAX"), 20_000), (a("MODE"), Mode.OPEN_LOOP)])
        run_tick(board, plant.position_counts + 5000, plant.force_count, profile)
        assert board.faults & FaultBit.SENSOR


def test_nothing_the_tick_runs_builds_a_container_or_an_object() -> None:
    codes: set[types.CodeType] = set()
    c_calls: set[object] = set()

    def hook(frame: types.FrameType, event: str, arg: object) -> None:
        if event == "call":
            codes.add(frame.f_code)
        elif event == "c_call":
            c_calls.add(arg)

    every_path(lambda: sys.setprofile(hook))
    c_calls.discard(sys.setprofile)
    names = {f"{code.co_filename.rsplit('/', 2)[-1]}:{code.co_qualname}" for code in codes}
    assert any("fw_tick" in n for n in names) and any("ComplianceMode.duty" in n for n in names)
    assert not [n for n in names if n.rsplit(".", 1)[-1] in ("__init__", "__new__", "__post_init__")]
    assert not [f for f in c_calls if isinstance(f, type) and f not in SCALARS], "calls a type"
    builders = {
        f"{code.co_qualname}: {ins.opname}"
        for code in codes
        for ins in dis.get_instructions(code)
        if ins.opname in BUILDS
    }
    assert not builders, sorted(builders)


TRACED_TICKS_SCRIPT = """
import json, sys, tracemalloc
from emulator.firmware.board import Board
from emulator.plant import make_plant
from protocol.constants import Mode
from protocol.registers import by_name

mode = Mode(int(sys.argv[1]))
a = lambda name: by_name(name).address
regs = {"FORCE_LIMIT": 0, "WATCHDOG_MS": 0, "SOFT_MIN": 0, "SOFT_MAX": 20_000, "FORCE_PWM_DITHER": 1}
board = Board(0x10, registers=regs)
plant = make_plant("linear")
plant.set_clamped(mode in (Mode.EXCITATION, Mode.FORCE, Mode.OPEN_LOOP))
board.write([(a("POSITION_SETPOINT"), board.position_counts + 300), (a("PWM_OPEN_LOOP"), 30)])
board.write([(a("FORCE_SETPOINT"), 2000), (a("MODE"), int(mode))])
for _ in range(50):
    board.feed_watchdog()
    plant.step(board.fw_tick(plant.position_counts, plant.force_count))
tracemalloc.start()
before, _ = tracemalloc.get_traced_memory()
for _ in range(2000):
    board.fw_tick(plant.position_counts, plant.force_count)
after, peak = tracemalloc.get_traced_memory()
print(json.dumps([int(board.mode), after - before, peak - before]))
"""


@pytest.mark.parametrize("mode", list(Mode))
def test_traced_memory_does_not_grow_over_the_ticks(mode: Mode) -> None:
    """Measured in a fresh interpreter: tracemalloc counts every thread's allocations, and a test runner's
    own threads (pytest-xdist's link to its workers) allocate meanwhile."""
    argv = [sys.executable, "-c", TRACED_TICKS_SCRIPT, str(int(mode))]
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    board_mode, kept, peak = json.loads(done.stdout)
    assert board_mode == mode
    assert kept < 512
    assert peak < 1024
