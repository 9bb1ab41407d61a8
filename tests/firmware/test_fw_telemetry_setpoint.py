"""The telemetry setpoint in each mode's unit, as the protocol documents it: the position target in mm,
the force setpoint in N, and in compliance mode the inner force loop's reference r_F of eq (41)-(42) in N."""

from __future__ import annotations

import pytest

from emulator.firmware.board import Board
from emulator.plant import make_plant
from protocol.constants import Mode
from protocol.registers import by_name
from protocol.values import telemetry_setpoint, to_raw


def _write(board: Board, **values: float) -> None:
    pairs = [(by_name(k).address, int(v) if k == "MODE" else to_raw(k, v)) for k, v in values.items()]
    assert board.write(pairs) is None


def test_each_mode_reports_its_setpoint_in_its_unit() -> None:
    plant = make_plant("nonlinear", seed=1)
    board = Board(0x10, registers={"WATCHDOG_MS": 0})
    board.observe(plant)
    _write(board, POSITION_SETPOINT=80.0, MODE=Mode.POSITION)
    board.tick(plant)
    s = board.sample()
    assert telemetry_setpoint(s.mode, s.setpoint) == pytest.approx(80.0)
    for _ in range(100):
        board.tick(plant)
    # compliance starts with I = F_measured - ks e, so its first force reference is the measured force
    # (docs/paper.md, Compliance); with the target 20 mm away the reference then grows by ks e
    _write(board, KS=2.0, KI=0.0, POSITION_SETPOINT=board.position_mm, MODE=Mode.COMPLIANCE)
    board.tick(plant)
    s = board.sample()
    assert s.mode == Mode.COMPLIANCE
    assert telemetry_setpoint(s.mode, s.setpoint) == pytest.approx(board.force_n, abs=0.01)
    _write(board, FORCE_SETPOINT=35.0, MODE=Mode.FORCE)
    board.tick(plant)
    s = board.sample()
    assert telemetry_setpoint(s.mode, s.setpoint) == pytest.approx(35.0)
