"""Force-loop PWM dither (FORCE_PWM_DITHER): error-feedback rounding of the command, its effect on %e_ss."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.firmware.actuation import dither_round, round_pwm
from emulator.firmware.board import Board
from emulator.plant import make_plant
from emulator.plant.presets import PREVIOUS_DEFAULT, load_preset
from protocol.constants import ErrorCode, Mode
from protocol.registers import by_name
from protocol.values import to_raw

PRESET = load_preset(PREVIOUS_DEFAULT)
"""The plant this test was tuned on (main 62b62a1's default, kept as a preset): the test is about a
mechanism (the firmware's or the workflow's), not about how close the default plant comes to the paper,
which docs/plant.md and the campaign's report measure."""

LIMIT = 255.0
# eq (40): 90 N lies 0.67 of the way between two ADC counts (n_p = 17.67), so the loop must dither
TARGET_N = 90.0
STEADY_TICKS = 50  # the metric's 0.5 s steady-state window


def _addr(name: str) -> int:
    return by_name(name).address


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-LIMIT, LIMIT), min_size=1, max_size=200))
def test_dither_keeps_the_sum_of_applied_commands_within_half_a_count(commands: list[float]) -> None:
    residual = 0.0
    applied_sum = 0.0
    for u in commands:
        applied = dither_round(u, residual, LIMIT)
        assert isinstance(applied, int) and -LIMIT <= applied <= LIMIT
        residual += u - applied
        applied_sum += applied
        assert abs(residual) <= 0.5 + 1e-9
    assert abs(sum(commands) - applied_sum) <= 0.5 + 1e-9


def test_dither_averages_a_fractional_command_where_plain_rounding_cannot() -> None:
    residual = 0.0
    applied = []
    for _ in range(100):
        p = dither_round(10.3, residual, LIMIT)
        residual += 10.3 - p
        applied.append(p)
    assert set(applied) == {10, 11}
    assert np.mean(applied) == pytest.approx(10.3, abs=0.005)
    assert round_pwm(10.3) == 10  # plain rounding: a 0.3-count bias forever


def test_dither_never_rounds_past_the_limit() -> None:
    assert dither_round(200.0, 0.5, 200.0) == 200
    assert dither_round(-200.0, -0.5, 200.0) == -200


def test_dither_register_defaults_off_and_refuses_other_values() -> None:
    board = Board(0x10)
    assert board.read_raw(_addr("FORCE_PWM_DITHER")) == 0
    dither = _addr("FORCE_PWM_DITHER")
    assert board.write([(dither, 2)]) == (ErrorCode.OUT_OF_RANGE, dither)
    assert board.read_raw(_addr("FORCE_PWM_DITHER")) == 0


def _force_step(dither: int) -> tuple[np.ndarray, np.ndarray]:
    """Force PFC-O (paper gains, offset-free) on the clamped nonlinear plant: 2 s at 0 N, 3 s at TARGET_N."""
    plant = make_plant("nonlinear", PRESET)
    plant.set_clamped(True)
    board = Board(0x10, registers={"PWM_DEADZONE": 41, "WATCHDOG_MS": 0, "FORCE_PWM_DITHER": dither})
    board.observe(plant)
    assert board.write([(_addr("MODE"), int(Mode.FORCE))]) is None
    for _ in range(200):
        board.tick(plant)
    setpoint = by_name("FORCE_SETPOINT")
    assert board.write([(setpoint.address, to_raw(setpoint, TARGET_N))]) is None
    force = np.empty(300)
    duty = np.empty(300)
    for k in range(300):
        board.tick(plant)
        force[k] = board.force_n
        duty[k] = board.pwm_applied
    return force, duty


def test_dither_removes_the_rounding_bias_of_the_force_loop() -> None:
    plain, _ = _force_step(0)
    dithered, duty = _force_step(1)
    ess_plain = 100.0 * abs(TARGET_N - plain[-STEADY_TICKS:].mean()) / TARGET_N
    ess_dithered = 100.0 * abs(TARGET_N - dithered[-STEADY_TICKS:].mean()) / TARGET_N
    # the setpoint lies between ADC counts: plain rounding lets the loop rest on one count (its rounding
    # residual holds the offset-free law off the setpoint), the dithered loop alternates between the counts
    # and averages to the setpoint (the paper's %e_ss 0.08 %; the target < 0.1 %)
    assert len(set(dithered[-STEADY_TICKS:])) >= 2
    assert ess_dithered < 0.1 < ess_plain
    assert len(set(duty[-STEADY_TICKS:])) >= 2  # the duty itself alternates between neighbouring counts


def test_dither_leaves_position_mode_alone() -> None:
    def duties(dither: int) -> list[int]:
        plant = make_plant("nonlinear", PRESET)
        board = Board(0x10, registers={"PWM_DEADZONE": 41, "WATCHDOG_MS": 0, "FORCE_PWM_DITHER": dither})
        board.observe(plant)
        target = plant.position_counts + 500
        writes = [(_addr("POSITION_SETPOINT"), target), (_addr("MODE"), int(Mode.POSITION))]
        assert board.write(writes) is None
        out = []
        for _ in range(100):
            board.tick(plant)
            out.append(board.pwm_applied)
        return out

    assert duties(1) == duties(0)
