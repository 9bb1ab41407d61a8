"""PFC-O runtime numerics: the laws' algebra against the prediction form of docs/paper.md, offset-freedom
under model mismatch, bumpless reset, and eq (41)-(42) with anti-windup."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.firmware.actuation import in_deadband
from emulator.firmware.board import Board
from emulator.firmware.compliance import ComplianceLaw
from emulator.firmware.pfc import PfcController, PfcGains, model_steady_state
from emulator.firmware.safety import (
    Watchdog,
    force_limit_exceeded,
    sensor_fault,
    soft_limit_violated,
    watchdog_ticks,
)
from emulator.plant import make_plant
from emulator.plant.params import PAPER_FORCE_ARX, ArxParams, LinearParams
from protocol.constants import ControlLaw, Mode
from protocol.firmware import ENCODER_JUMP_COUNTS, force_e4
from protocol.registers import by_name
from protocol.values import to_raw

A_F = (-0.6513, -0.2287, -0.05708)
B_F = (0.04097, 0.04577, 0.01379)


def _design(a, b, psi: float, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray, float]:
    A = np.array([[-a[0], -a[1], -a[2]], [1.0, 0, 0], [0, 1.0, 0]])
    B = np.array([1.0, 0, 0])
    C = np.array(b)
    S = sum(C @ np.linalg.matrix_power(A, i) @ B for i in range(n))
    can = C @ np.linalg.matrix_power(A, n)
    kc = (can - psi**n * C) / S
    pc = (1 - psi**n) / S
    return A, C, can, float(S), kc, pc


def _gains(psi: float = 0.92, n: int = 2) -> PfcGains:
    _, _, _, _, kc, pc = _design(A_F, B_F, psi, n)
    return PfcGains(A_F, B_F, tuple(kc), pc, (5.62, 3.18, -1.04), psi, n)


@settings(max_examples=50, deadline=None)
@given(
    x=st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3),
    r=st.floats(-100, 100),
    y=st.floats(-100, 100),
    n=st.integers(1, 5),
)
def test_laws_equal_the_prediction_form(x: list[float], r: float, y: float, n: int) -> None:
    """u = (w(k+n) - C A^n x - d) / S with w = r - (r - y) psi^n (eq 15); d = y - C x for the independent
    model, and y_k replaced by C x with d = 0 for the paper's law (docs/paper.md, PFC law)."""
    psi = 0.9
    _, C, can, S, _, _ = _design(A_F, B_F, psi, n)
    xs = np.array(x)
    for law in ControlLaw:
        ctrl = PfcController(_gains(psi, n), law)
        ctrl.x1, ctrl.x2, ctrl.x3 = x
        if law is ControlLaw.OFFSET_FREE:
            d = y - C @ xs
            expected = (r - (r - y) * psi**n - can @ xs - d) / S
        else:
            y_hat = C @ xs
            expected = (r - (r - y_hat) * psi**n - can @ xs) / S
        assert ctrl.output(r, y) == pytest.approx(expected, rel=1e-9, abs=1e-9)


def test_offset_free_bumpless_reset_continues_the_previous_command() -> None:
    ctrl = PfcController(_gains(), ControlLaw.OFFSET_FREE)
    ctrl.reset(y=40.0, u_prev=25.0)
    assert ctrl.x1 == ctrl.x2 == ctrl.x3 == pytest.approx(model_steady_state(A_F, 25.0))
    assert ctrl.output(40.0, 40.0) == pytest.approx(25.0)
    # the paper's observer starts with zero innovation: C x_hat = y
    paper = PfcController(_gains(), ControlLaw.PAPER)
    paper.reset(y=40.0, u_prev=25.0)
    assert paper.predicted_output() == pytest.approx(40.0)


@pytest.mark.parametrize("gain_error", [0.7, 1.4])
def test_offset_free_law_removes_the_offset_of_a_wrong_model(gain_error: float) -> None:
    """The force plant's gain differs from the model in the registers (eq 7): the independent-model law still
    settles on the setpoint, the paper's law does not (docs/paper.md, PFC law: offset)."""
    wrong = ArxParams(a=PAPER_FORCE_ARX.a, b=tuple(gain_error * b for b in PAPER_FORCE_ARX.b))
    finals = {}
    for law in ControlLaw:
        board = Board(
            0x10, ideal_io=True, registers={"CONTROL_LAW": int(law), "FORCE_LIMIT": 0, "SOFT_MIN": 0}
        )
        plant = make_plant("linear", LinearParams(force=wrong, initial_position_mm=100.0))
        board.write(
            [
                (by_name("FORCE_SETPOINT").address, to_raw("FORCE_SETPOINT", 30.0)),
                (by_name("MODE").address, int(Mode.FORCE)),
            ]
        )
        for _ in range(400):
            board.feed_watchdog()
            board.tick(plant)
        finals[law] = board.force_n
    assert finals[ControlLaw.OFFSET_FREE] == pytest.approx(30.0, abs=1e-3)
    assert abs(finals[ControlLaw.PAPER] - 30.0) > 0.5


def test_compliance_recursion_eq_41_42_is_exact() -> None:
    # ks 0.5 N/mm (KS 500), kI 0.1 N/(mm s) (KI 100); bounds 120 N and 140 N (raw 0.01 N)
    law = ComplianceLaw(ks_raw=500, ki_raw=100, integral_limit_raw=12_000, reference_limit_raw=14_000)
    adc = 121  # eq (40): 104.9074 - 0.8437 * 121 = 2.8197 N, exactly 28_197_000 x 1e-7 N
    law.reset(error_counts=0, adc=adc)
    assert law.integral == 28_197_000
    integral = Fraction(28_197, 10_000)  # N
    rng = np.random.default_rng(1)
    for e in rng.integers(-2_000, 2_000, 200):  # encoder counts of error (+-20 mm)
        e_mm = Fraction(int(e), 100)
        integral += Fraction(1, 10) * Fraction(1, 100) * e_mm  # eq (42), kI Ts e
        expected = Fraction(1, 2) * e_mm + integral  # eq (41)
        assert Fraction(law.reference(int(e), False, False), 10_000_000) == expected
        assert not law.held


def test_compliance_anti_windup_rules() -> None:
    # ks 2 N/mm, kI 10 N/(mm s): a 10 mm error (1000 counts) steps I by 0.1 N per tick
    law = ComplianceLaw(ks_raw=2_000, ki_raw=10_000, integral_limit_raw=500, reference_limit_raw=5_000)
    law.reset(0, 0)
    law.integral = 0
    law.reference(1_000, pwm_high=True, pwm_low=False)  # would push further into +saturation: held
    assert law.integral == 0 and law.held
    law.reference(-1_000, pwm_high=True, pwm_low=False)  # unwinding out of it is allowed
    assert law.integral_n == -1.0
    for _ in range(100):
        law.reference(-1_000, False, False)
    assert law.integral_n == -5.0 and law.held  # the integrator bound
    assert law.reference(-4_000, False, False) == -50 * 10_000_000  # the reference bound
    assert law.reference(0, False, False) == -5 * 10_000_000


def test_force_limit_and_deadband_edges_are_exact() -> None:
    # FORCE_LIMIT 140 N: n_p = -41 gives 104.9074 + 34.5917 = 139.4991 N, n_p = -42 gives 140.3428 N
    assert not force_limit_exceeded(force_e4(-41), 14_000) and force_limit_exceeded(force_e4(-42), 14_000)
    # an edge no ADC count meets, approached from both sides in 1e-4 N: exactly the limit is not exceeded
    assert not force_limit_exceeded(1_400_000, 14_000) and force_limit_exceeded(1_400_001, 14_000)
    assert force_limit_exceeded(-1_400_001, 14_000) and not force_limit_exceeded(-1_400_000, 14_000)
    assert in_deadband(5, 5) and in_deadband(-5, 5) and not in_deadband(6, 5) and not in_deadband(0, 0)


def test_watchdog_counts_device_ticks() -> None:
    assert [watchdog_ticks(ms) for ms in (0, 1, 10, 11, 500)] == [0, 1, 1, 2, 50]
    dog = Watchdog(30)
    assert [dog.tick(True) for _ in range(4)] == [False, False, False, True]
    dog.feed()
    assert not any(dog.tick(True) for _ in range(3))
    assert not any(dog.tick(False) for _ in range(100))


def test_sensor_plausibility() -> None:
    assert not sensor_fault(10_000, 9_900, 100)
    assert not sensor_fault(10_000, 8_500, 100)  # 15 mm in one tick: the fastest plant's reversal
    assert not sensor_fault(10_000, 10_000 - ENCODER_JUMP_COUNTS, 100)
    assert sensor_fault(10_000, 10_000 - ENCODER_JUMP_COUNTS - 1, 100)
    assert sensor_fault(10_000, 10_000 + ENCODER_JUMP_COUNTS + 1, 100)
    assert sensor_fault(10_000, 10_000, 1023)
    assert sensor_fault(10_000, 10_000, -1024)


def test_limit_rules() -> None:
    assert soft_limit_violated(150, -10, 200, 19_800)  # below SOFT_MIN and driving further down
    assert not soft_limit_violated(150, 10, 200, 19_800)  # below, but driving back
    assert not soft_limit_violated(150, 0, 200, 19_800)
    assert soft_limit_violated(19_900, 1, 200, 19_800)
    assert not soft_limit_violated(10_000, -255, 200, 19_800)
    assert force_limit_exceeded(-1_405_000, 14_000) and force_limit_exceeded(1_410_000, 14_000)
    assert not force_limit_exceeded(1_399_000, 14_000)
    assert not force_limit_exceeded(10**10, 0)  # 0 disables the check
