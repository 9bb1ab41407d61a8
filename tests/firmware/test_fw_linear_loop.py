"""On the linear plants (eq 6, eq 7) with the paper's default gains, the emulated loop equals an independent
python-control simulation of the same closed loop, sample for sample, to 1e-6 relative; and the closed loop
has the poles and step metrics docs/paper.md states (PFC law)."""

from __future__ import annotations

import control
import numpy as np
import pytest
from fw_reference import decode_bank, simulate

from emulator.firmware.board import Board
from emulator.plant import make_plant
from emulator.plant.params import LinearParams
from protocol.constants import ControlLaw, Mode
from protocol.registers import by_name
from protocol.values import to_engineering, to_raw

TICKS = 300
RTOL = 1e-6


def _addr(name: str) -> int:
    return by_name(name).address


def _board(law: ControlLaw) -> Board:
    # ideal_io: true outputs and unrounded duties (no encoder/ADC/PWM quantisation), so the loop is linear;
    # the force channel of the linear plant is not a physical force while the rod moves: no force limit
    return Board(
        0x10,
        ideal_io=True,
        registers={"CONTROL_LAW": int(law), "FORCE_LIMIT": 0, "SOFT_MIN": 0, "WATCHDOG_MS": 0},
    )


def _run(board: Board, y0_mm: float, mode: Mode, setpoint: tuple[str, int]) -> tuple[np.ndarray, np.ndarray]:
    plant = make_plant("linear", LinearParams(initial_position_mm=y0_mm))
    assert board.write([(_addr(setpoint[0]), setpoint[1]), (_addr("MODE"), int(mode))]) is None
    y = np.empty(TICKS)
    u = np.empty(TICKS)
    for k in range(TICKS):
        board.tick(plant)
        y[k] = board.position_mm if mode is Mode.POSITION else board.force_n
        u[k] = board.duty
    return y, u


def _assert_matches(actual: np.ndarray, expected: np.ndarray) -> None:
    scale = np.max(np.abs(expected))
    assert scale > 0
    err = np.max(np.abs(actual - expected))
    assert err <= RTOL * scale, f"max deviation {err:.3e} > {RTOL:g} x {scale:.3e}"


@pytest.mark.parametrize("law", [ControlLaw.PAPER, ControlLaw.OFFSET_FREE])
@pytest.mark.parametrize("y0_mm", [0.0, 100.0])
def test_position_step_matches_python_control(law: ControlLaw, y0_mm: float) -> None:
    board = _board(law)
    step_mm = 5.0  # small enough not to saturate the PWM
    setpoint_raw = to_raw("POSITION_SETPOINT", y0_mm + step_mm)
    y, u = _run(board, y0_mm, Mode.POSITION, ("POSITION_SETPOINT", setpoint_raw))
    assert np.max(np.abs(u)) < 255.0, "the step saturated: the comparison would not be linear"
    bank = decode_bank(board.read_raw, "POSITION")
    r = to_engineering("POSITION_SETPOINT", setpoint_raw)
    y_ref, u_ref = simulate(bank, law, r, y0_mm, TICKS)
    _assert_matches(y, y_ref)
    _assert_matches(u, u_ref)
    if law is ControlLaw.OFFSET_FREE or y0_mm == 0.0:
        # a clean step from rest: it reaches the setpoint
        assert y[-1] == pytest.approx(r, abs=1e-3 * step_mm)


@pytest.mark.parametrize("law", [ControlLaw.PAPER, ControlLaw.OFFSET_FREE])
def test_force_step_matches_python_control(law: ControlLaw) -> None:
    board = _board(law)
    setpoint_raw = to_raw("FORCE_SETPOINT", 20.0)
    y, u = _run(board, 100.0, Mode.FORCE, ("FORCE_SETPOINT", setpoint_raw))
    assert np.max(np.abs(u)) < 255.0
    bank = decode_bank(board.read_raw, "FORCE")
    y_ref, u_ref = simulate(bank, law, to_engineering("FORCE_SETPOINT", setpoint_raw), 0.0, TICKS)
    _assert_matches(y, y_ref)
    _assert_matches(u, u_ref)
    assert y[-1] == pytest.approx(20.0, rel=1e-3)


def test_position_loop_poles_and_step_metrics_are_the_corrected_paper_s() -> None:
    board = _board(ControlLaw.OFFSET_FREE)
    bank = decode_bank(board.read_raw, "POSITION")
    controller_poles = np.sort(np.linalg.eigvals(bank.A - bank.B @ bank.kc.reshape(1, 3)).real)
    np.testing.assert_allclose(controller_poles, [-0.073, 0.400, 0.950], atol=5e-4)
    observer_poles = np.sort(np.linalg.eigvals(bank.A - bank.kob.reshape(3, 1) @ bank.C).real)
    # K_ob is quantised to 1e-4 in the registers: the placed poles move by ~3e-5
    np.testing.assert_allclose(observer_poles, [0.001, 0.04, 0.05], atol=1e-4)
    # the emulated step response itself, from rest at 0 mm (both laws give the same r -> y response here)
    for law in (ControlLaw.PAPER, ControlLaw.OFFSET_FREE):
        y, _ = _run(_board(law), 0.0, Mode.POSITION, ("POSITION_SETPOINT", to_raw("POSITION_SETPOINT", 5.0)))
        t = np.arange(TICKS) * 0.01
        info = control.step_info(y / 5.0, T=t, SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
        assert info["RiseTime"] == pytest.approx(0.43, abs=0.005)
        assert info["SettlingTime"] == pytest.approx(0.78, abs=0.005)
        assert info["Overshoot"] < 0.1


def test_force_loop_step_metrics_are_the_corrected_paper_s() -> None:
    setpoint = ("FORCE_SETPOINT", to_raw("FORCE_SETPOINT", 20.0))
    y, _ = _run(_board(ControlLaw.OFFSET_FREE), 100.0, Mode.FORCE, setpoint)
    t = np.arange(TICKS) * 0.01
    info = control.step_info(y / 20.0, T=t, SettlingTimeThreshold=0.02, RiseTimeLimits=(0.1, 0.9))
    assert info["RiseTime"] == pytest.approx(0.27, abs=0.005)
    assert info["SettlingTime"] == pytest.approx(0.48, abs=0.005)
