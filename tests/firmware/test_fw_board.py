"""The actuator board in-process: register writes, safety, faults, bumpless mode changes, excitation timing,
dead-zone compensation, compliance anti-windup, and a position step on the nonlinear plant."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.firmware.board import Board
from emulator.firmware.excitation import PrbsGenerator
from emulator.plant import make_plant
from emulator.plant.params import LinearParams
from protocol.constants import ErrorCode, ExcitationKind, FaultBit, Mode, StatusBit
from protocol.messages import ErrorReply, IdentifyReply, IdentifyRequest, ReadReply, ReadRequest, WriteRequest
from protocol.register_map import ACTUATOR_REGISTERS
from protocol.registers import by_name
from protocol.values import to_raw

ADDRESS = 0x10


def a(name: str) -> int:
    return by_name(name).address


def raw(board: Board, name: str) -> int:
    return board.read_raw(a(name))


def run(board: Board, plant, ticks: int, feed: bool = True) -> list[int]:
    duties = []
    for _ in range(ticks):
        if feed:
            board.feed_watchdog()
        board.tick(plant)
        duties.append(board.pwm_applied)
    return duties


# -- register file ---------------------------------------------------------------------------------------
def test_out_of_range_write_is_refused_with_its_code_and_changes_nothing() -> None:
    board = Board(ADDRESS)
    before = raw(board, "PWM_LIMIT")
    assert board.write([(a("PWM_LIMIT"), 256)]) == (ErrorCode.OUT_OF_RANGE, a("PWM_LIMIT"))
    assert raw(board, "PWM_LIMIT") == before
    assert board.write([(a("POSITION_SETPOINT"), -1)]) == (ErrorCode.OUT_OF_RANGE, a("POSITION_SETPOINT"))
    assert board.write([(a("STATUS"), 0)]) == (ErrorCode.READ_ONLY, a("STATUS"))
    assert board.write([(0xEE, 0)]) == (ErrorCode.UNKNOWN_REGISTER, 0xEE)
    # the same over the message interface
    reply = board.handle(WriteRequest(ADDRESS, 7, [(a("PWM_DEADZONE"), 255)]))
    assert isinstance(reply, ErrorReply)
    assert (reply.code, reply.register, reply.seq) == (ErrorCode.OUT_OF_RANGE, a("PWM_DEADZONE"), 7)
    assert raw(board, "PWM_DEADZONE") == 0


def test_multi_write_is_all_or_nothing() -> None:
    board = Board(ADDRESS)
    good = [(a("PWM_LIMIT"), 100), (a("PWM_DEADZONE"), 30), (a("KS"), 2000)]
    assert board.write([*good, (a("SOFT_MAX"), 99_999)]) == (ErrorCode.OUT_OF_RANGE, a("SOFT_MAX"))
    assert [raw(board, n) for n in ("PWM_LIMIT", "PWM_DEADZONE", "KS")] == [255, 0, 1000]
    # a repeated register refuses the whole write too
    assert board.write([*good, (a("PWM_LIMIT"), 50)]) == (ErrorCode.BAD_VALUE, a("PWM_LIMIT"))
    assert board.write(good) is None
    assert [raw(board, n) for n in ("PWM_LIMIT", "PWM_DEADZONE", "KS")] == [100, 30, 2000]


_WRITABLE = [r for r in ACTUATOR_REGISTERS if r.writable and r.name not in ("MODE", "CLEAR_FAULTS")]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(
        st.tuples(st.sampled_from(_WRITABLE), st.integers(-70_000, 70_000)),
        min_size=1,
        max_size=6,
        unique_by=lambda p: p[0].address,
    )
)
def test_any_write_is_applied_whole_or_not_at_all(pairs) -> None:
    board = Board(ADDRESS)
    before = {r.address: board.read_raw(r.address) for r in _WRITABLE}
    issue = board.write([(r.address, v) for r, v in pairs])
    after = {r.address: board.read_raw(r.address) for r in _WRITABLE}
    in_range = all(r.minimum <= v <= r.maximum for r, v in pairs)
    # registers that are checked together (docs/protocol.md): soft limits ordered; a square wave with both
    # levels (SQUARE_HIGH_TICKS below SQUARE_PERIOD); a position knee off or inside (dead zone, 255)
    new = dict(before) | {r.address: v for r, v in pairs}
    period, high = new[a("SQUARE_PERIOD")], new[a("SQUARE_HIGH_TICKS")]
    knee_command, knee_pwm = new[a("POSITION_KNEE_COMMAND")], new[a("POSITION_KNEE_PWM")]
    ordered = (
        new[a("SOFT_MIN")] <= new[a("SOFT_MAX")]
        and period >= 2
        and 0 <= high < period
        and (knee_command == 0 or (0 < knee_command < 255 and new[a("PWM_DEADZONE")] < knee_pwm < 255))
    )
    if in_range and ordered:
        assert issue is None
        assert after == before | {r.address: v for r, v in pairs}
    else:
        assert issue is not None
        assert after == before


def test_gain_banks_and_law_are_written_only_while_idle() -> None:
    board = Board(ADDRESS, registers={"WATCHDOG_MS": 0})
    plant = make_plant("linear")
    assert board.write([(a("MODE"), Mode.POSITION)]) is None
    run(board, plant, 2)
    assert board.write([(a("POSITION_KC1"), 0)]) == (ErrorCode.WRONG_MODE, a("POSITION_KC1"))
    assert board.write([(a("CONTROL_LAW"), 0)]) == (ErrorCode.WRONG_MODE, a("CONTROL_LAW"))
    assert board.write([(a("MODE"), Mode.IDLE)]) is None
    assert board.write([(a("POSITION_KC1"), 0), (a("CONTROL_LAW"), 0)]) is None


def test_identify_and_read_replies() -> None:
    board = Board(ADDRESS)
    ident = board.handle(IdentifyRequest(ADDRESS, 3))
    assert isinstance(ident, IdentifyReply)
    assert ident.seq == 3 and ident.device_kind == 1 and ident.board_id == raw(board, "BOARD_ID")
    reply = board.handle(ReadRequest(ADDRESS, 4, [a("MODE"), a("PWM_LIMIT")]))
    assert isinstance(reply, ReadReply) and reply.as_dict() == {a("MODE"): 0, a("PWM_LIMIT"): 255}
    refused = board.handle(ReadRequest(ADDRESS, 5, [a("MODE"), a("CLEAR_FAULTS")]))
    assert isinstance(refused, ErrorReply) and refused.code is ErrorCode.WRITE_ONLY


# -- safety -------------------------------------------------------------------------------------------------
def test_watchdog_trips_after_its_timeout_in_device_ticks_and_recovers() -> None:
    board = Board(ADDRESS, registers={"WATCHDOG_MS": 100})  # 10 ticks
    plant = make_plant("linear")
    assert board.write([(a("PWM_OPEN_LOOP"), 20), (a("MODE"), Mode.OPEN_LOOP)]) is None
    board.feed_watchdog()
    duties = run(board, plant, 10, feed=False)
    assert duties == [20] * 10 and board.mode == Mode.OPEN_LOOP
    assert board.status & StatusBit.WATCHDOG_ARMED
    board.tick(plant)  # the 11th tick after the last frame: 100 ms have passed
    assert board.mode == Mode.IDLE and board.pwm_applied == 0
    assert board.faults & FaultBit.WATCHDOG
    # latched: further ticks keep it, and an active mode is refused
    run(board, plant, 5)
    assert board.faults & FaultBit.WATCHDOG
    assert board.write([(a("MODE"), Mode.OPEN_LOOP)]) == (ErrorCode.FAULT_ACTIVE, a("MODE"))
    # clearing the fault in the same write restarts the mode
    assert board.write([(a("CLEAR_FAULTS"), int(FaultBit.WATCHDOG)), (a("MODE"), Mode.OPEN_LOOP)]) is None
    assert board.faults == 0
    assert run(board, plant, 30) == [20] * 30  # fed every tick: no trip
    # idle never trips
    board.write([(a("MODE"), Mode.IDLE)])
    run(board, plant, 50, feed=False)
    assert board.faults == 0


def test_force_limit_trips_and_the_fault_stays_latched() -> None:
    board = Board(ADDRESS, registers={"FORCE_LIMIT": to_raw("FORCE_LIMIT", 30.0)})
    plant = make_plant("linear")
    board.write([(a("PWM_OPEN_LOOP"), 60), (a("MODE"), Mode.OPEN_LOOP)])  # eq 7: ~96 N at steady state
    run(board, plant, 100)
    assert board.mode == Mode.IDLE and board.faults == FaultBit.FORCE_LIMIT
    run(board, plant, 200)  # the force decays to 0 with the valves closed
    assert abs(board.force_n) < 1.0
    assert board.faults == FaultBit.FORCE_LIMIT
    assert raw(board, "FAULTS") == FaultBit.FORCE_LIMIT and raw(board, "STATUS") & StatusBit.FAULT_ACTIVE
    board.write([(a("CLEAR_FAULTS"), 0xFF)])
    assert raw(board, "FAULTS") == 0 and not raw(board, "STATUS") & StatusBit.FAULT_ACTIVE


def test_soft_limit_stops_outward_motion_but_allows_the_way_back() -> None:
    board = Board(ADDRESS, registers={"FORCE_LIMIT": 0, "SOFT_MAX": to_raw("SOFT_MAX", 110.0)})
    plant = make_plant("linear")  # starts at 100 mm
    board.write([(a("PWM_OPEN_LOOP"), 100), (a("MODE"), Mode.OPEN_LOOP)])
    for _ in range(200):
        board.feed_watchdog()
        board.tick(plant)
        if board.faults:
            break
    assert board.faults == FaultBit.SOFT_LIMIT and board.mode == Mode.IDLE and board.pwm_applied == 0
    assert 110.0 < board.position_mm < 111.0  # tripped on the first sample beyond SOFT_MAX
    board.write([(a("CLEAR_FAULTS"), 0xFF), (a("PWM_OPEN_LOOP"), -100), (a("MODE"), Mode.OPEN_LOOP)])
    run(board, plant, 20)
    assert board.faults == 0 and board.mode == Mode.OPEN_LOOP
    assert board.status & StatusBit.AT_SOFT_LIMIT or plant.position_mm <= 110.0


def test_lateness_overrun_is_a_warning_not_a_lockout() -> None:
    board = Board(ADDRESS)
    board.set_tick_lateness(12_000, 12_000, overrun=True)
    assert board.faults == FaultBit.OVERRUN
    assert raw(board, "LAST_TICK_LATENESS_US") == 12_000
    assert board.write([(a("MODE"), Mode.OPEN_LOOP)]) is None


# -- modes -------------------------------------------------------------------------------------------------
def test_mode_change_is_bumpless() -> None:
    """Open loop at a steady duty on the clamped rod, then force PFC-O with the setpoint at the measured
    force: the first closed-loop duty continues the open-loop one (offset-free law, dead-zone compensated)."""
    board = Board(ADDRESS, registers={"PWM_DEADZONE": 20})
    plant = make_plant("nonlinear", seed=3)
    plant.set_clamped(True)
    board.write([(a("PWM_OPEN_LOOP"), 80), (a("MODE"), Mode.OPEN_LOOP)])
    run(board, plant, 150)
    force_raw = to_raw("FORCE_SETPOINT", board.force_n)
    assert board.write([(a("FORCE_SETPOINT"), force_raw), (a("MODE"), Mode.FORCE)]) is None
    after = run(board, plant, 3)
    assert abs(after[0] - 80) <= 1
    # compliance entry: the integrator starts so that the force reference equals the measured force
    board.write([(a("MODE"), Mode.OPEN_LOOP)])
    run(board, plant, 150)
    board.write([(a("POSITION_SETPOINT"), board.position_counts + 500), (a("MODE"), Mode.COMPLIANCE)])
    run(board, plant, 1)
    # e = 5 mm, ks = 1 N/mm: r_F(0) = ks e + I with I = F - ks e, plus this tick's eq (42) step kI Ts e
    expected_n = board.force_n + 0.1 * 0.01 * 5.0
    assert board.setpoint_report == round(expected_n / 0.01)


def test_dead_zone_compensation_in_closed_loop_only() -> None:
    dz = 40
    board = Board(ADDRESS, registers={"PWM_DEADZONE": dz, "FORCE_LIMIT": 0, "WATCHDOG_MS": 0})
    plant = make_plant("linear")
    board.write([(a("PWM_OPEN_LOOP"), 10), (a("MODE"), Mode.OPEN_LOOP)])
    assert run(board, plant, 5) == [10] * 5  # raw in open loop
    board.write([(a("MODE"), Mode.IDLE)])
    run(board, plant, 5)
    target = board.position_counts + 30  # 0.3 mm: a small command
    board.write([(a("POSITION_SETPOINT"), target), (a("MODE"), Mode.POSITION)])
    duties = run(board, plant, 60)
    nonzero = [d for d in duties if d != 0]
    assert nonzero and all(abs(d) > dz for d in nonzero)
    # the first command Pc * 0.3 mm ~ 7 counts maps to dz + 7 * (255 - dz) / 255
    u0 = round(board.regs.engineering(a("POSITION_PC")) * 0.3)
    assert duties[0] == round(dz + u0 * (255 - dz) / 255)


def test_pwm_limit_clamps_every_mode() -> None:
    board = Board(ADDRESS, registers={"PWM_LIMIT": 60, "PWM_DEADZONE": 30, "FORCE_LIMIT": 0})
    plant = make_plant("linear")
    board.write([(a("PWM_OPEN_LOOP"), -200), (a("MODE"), Mode.OPEN_LOOP)])
    assert run(board, plant, 3) == [-60] * 3
    assert board.status & StatusBit.PWM_SATURATED
    board.write([(a("MODE"), Mode.IDLE)])
    board.write([(a("FORCE_SETPOINT"), to_raw("FORCE_SETPOINT", 100.0)), (a("MODE"), Mode.FORCE)])
    duties = run(board, plant, 20)
    assert max(abs(d) for d in duties) <= 60 and 60 in duties


@pytest.mark.parametrize("kind", [ExcitationKind.PRBS, ExcitationKind.SQUARE])
def test_excitation_timing_is_exact_from_the_mode_entry(kind: ExcitationKind) -> None:
    regs = {
        "EXC_KIND": int(kind),
        "PRBS_SEED": 0x1D3,
        "PRBS_BITS": 7,
        "PRBS_HOLD": 3,
        "PRBS_AMPLITUDE": 20,
        "PRBS_OFFSET": 62,
        "SQUARE_PERIOD": 40,
        "SQUARE_AMPLITUDE": 30,
        "SQUARE_OFFSET": 5,
        "PWM_DEADZONE": 41,  # not applied to excitation: identification sees the raw valve
        "FORCE_LIMIT": 0,
    }
    board = Board(ADDRESS, registers=regs)
    plant = make_plant("linear", LinearParams())
    plant.set_clamped(True)
    run(board, plant, 7)  # idle first: the sequence starts at the entry tick, not at power-up
    board.write([(a("MODE"), Mode.EXCITATION)])
    duties = run(board, plant, 400)
    if kind is ExcitationKind.PRBS:
        gen = PrbsGenerator(0x1D3, 7, 3, 20, 62)
        assert duties == [gen.next_pwm() for _ in range(400)]
        # and the sequence repeats after 3 * (2^7 - 1) ticks
        assert duties[: 400 - 381] == duties[381:]
    else:
        assert duties == ([35] * 20 + [-25] * 20) * 10
    # the same seed gives the same sequence on another board
    again = Board(ADDRESS, registers=regs)
    again.write([(a("MODE"), Mode.EXCITATION)])
    other = make_plant("linear")
    other.set_clamped(True)
    assert run(again, other, 400) == duties


def test_prbs_seed_zero_in_the_register_length_is_refused() -> None:
    board = Board(ADDRESS, registers={"PRBS_BITS": 4, "PRBS_SEED": 0x30})  # 0x30 & 0xF == 0
    assert board.write([(a("MODE"), Mode.EXCITATION)]) == (ErrorCode.BAD_VALUE, a("PRBS_SEED"))
    assert board.write([(a("PRBS_SEED"), 0x31), (a("MODE"), Mode.EXCITATION)]) is None


def test_compliance_anti_windup_on_a_clamped_rod() -> None:
    """On a clamped rod, move the compliance target 60 mm away with ks = 2 N/mm: r_F = 120 N + I is more than
    the actuator can push, the PWM saturates, and the integrator must hold instead of winding up (without
    anti-windup it would grow by kI Ts e = 0.06 N per tick); back on target the force reference is back at
    once."""
    board = Board(ADDRESS, registers={"KS": to_raw("KS", 2.0), "KI": to_raw("KI", 0.1), "WATCHDOG_MS": 0})
    plant = make_plant("nonlinear", seed=5)
    plant.set_clamped(True)
    run(board, plant, 5)
    start = board.position_counts
    # enter on target (bumpless: I = measured force), then move the target
    board.write([(a("POSITION_SETPOINT"), start), (a("MODE"), Mode.COMPLIANCE)])
    run(board, plant, 50)
    integral_before = board.modes[Mode.COMPLIANCE].law.integral_n
    board.write([(a("POSITION_SETPOINT"), start + 6000)])
    run(board, plant, 300)
    assert board.status & StatusBit.PWM_SATURATED
    assert board.status & StatusBit.INTEGRATOR_CLAMPED
    held = board.modes[Mode.COMPLIANCE].law.integral_n
    run(board, plant, 1000)
    assert board.status & StatusBit.INTEGRATOR_CLAMPED
    assert abs(board.modes[Mode.COMPLIANCE].law.integral_n - held) < 1.0
    assert abs(held - integral_before) < 20.0  # it wound up at most while the force was rising
    board.write([(a("POSITION_SETPOINT"), start)])
    run(board, plant, 1)
    assert abs(board.setpoint_report * 0.01 - held) < 1.0  # r_F = ks * 0 + I at once


def test_position_step_on_the_nonlinear_plant_reaches_the_setpoint() -> None:
    # PWM_DEADZONE below the valve's 41-count dead zone: its minimum opening t_off moves the rod in a jump
    board = Board(ADDRESS, registers={"PWM_DEADZONE": 35})
    plant = make_plant("nonlinear", seed=1)
    board.write([(a("POSITION_SETPOINT"), to_raw("POSITION_SETPOINT", 100.0)), (a("MODE"), Mode.POSITION)])
    run(board, plant, 200)
    board.write([(a("POSITION_SETPOINT"), to_raw("POSITION_SETPOINT", 150.0))])
    y = []
    for _ in range(400):
        board.feed_watchdog()
        board.tick(plant)
        y.append(board.position_mm)
    y_arr = np.array(y)
    assert board.faults == 0
    assert np.argmax(y_arr > 145.0) < 50  # 90 % of the step within 0.5 s
    assert np.max(np.abs(y_arr[-100:] - 150.0)) < 1.0  # within 2 % of the step over the last second


TICK_MEMORY_SCRIPT = """
import json, sys, tracemalloc
from emulator.firmware.board import Board
from emulator.plant import make_plant
from protocol.constants import Mode
from protocol.registers import by_name

mode = Mode(int(sys.argv[1]))
a = lambda name: by_name(name).address
board = Board(0x10, registers={"FORCE_LIMIT": 0, "WATCHDOG_MS": 0, "SOFT_MIN": 0, "SOFT_MAX": 20_000})
plant = make_plant("linear")
plant.set_clamped(mode is Mode.EXCITATION)
board.write([(a("POSITION_SETPOINT"), board.position_counts + 300), (a("MODE"), int(mode))])
for _ in range(50):
    board.tick(plant)
tracemalloc.start()
before, _ = tracemalloc.get_traced_memory()
for _ in range(2000):
    board.tick(plant)
after, peak = tracemalloc.get_traced_memory()
print(json.dumps([after - before, peak - before]))
"""


@pytest.mark.parametrize("mode", [Mode.POSITION, Mode.COMPLIANCE, Mode.EXCITATION])
def test_the_tick_does_not_accumulate_memory(mode: Mode) -> None:
    """No container or object survives a tick: traced memory after 2000 more ticks is what it was, and the
    peak in between stays within a few temporaries (Python floats are the only per-tick objects). Measured
    in a fresh interpreter: tracemalloc counts every thread's allocations, and a test runner's own threads
    (pytest-xdist's link to its workers) allocate meanwhile."""
    argv = [sys.executable, "-c", TICK_MEMORY_SCRIPT, str(int(mode))]
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    kept, peak = json.loads(done.stdout)
    assert kept < 512
    assert peak < 2048
