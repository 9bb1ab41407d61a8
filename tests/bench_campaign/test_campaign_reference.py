"""The python-control reference of the simulation column: an independent closed loop, checked against an
LTI interconnection built here from the same matrices, and against the figures in docs/paper.md (PFC law)."""

from __future__ import annotations

import control
import numpy as np
import pytest

from bench.report.metrics import step_metrics
from bench.report.reference import (
    GainBank,
    bank_from_registers,
    equilibrium_output,
    quantize_force_n,
    quantize_position_mm,
    simulate_step,
)
from protocol.constants import DeviceKind
from protocol.registers import registers

TS = 0.01
DEFAULTS = {r.name: r.default * r.scale for r in registers(DeviceKind.ACTUATOR) if r.readable}


def identity(x: float) -> float:
    return x


def lti_closed_loop(bank: GainBank, law: str) -> control.StateSpace:
    """Plant + observer (paper) or plant + independent model (offset-free) with the law, as one LTI system."""
    a, b, c = bank.matrices()
    b = b.reshape(3, 1)
    c = c.reshape(1, 3)
    kc = np.array(bank.kc).reshape(1, 3)
    kob = np.array(bank.kob).reshape(3, 1)
    pc = bank.pc
    if law == "paper":  # u = Pc r - Kc xh
        acl = np.block([[a, -b @ kc], [kob @ c, a - b @ kc - kob @ c]])
    else:  # u = Pc (r - C x) - (Kc - Pc C) xm
        g = kc - pc * c
        acl = np.block([[a - pc * b @ c, -b @ g], [-pc * b @ c, a - b @ g]])
    bcl = np.vstack([b * pc, b * pc])
    ccl = np.hstack([c, np.zeros((1, 3))])
    return control.ss(acl, bcl, ccl, 0, TS)


@pytest.mark.parametrize("law", ["paper", "offset_free"])
@pytest.mark.parametrize("bank_name", ["position", "force"])
def test_the_reference_equals_the_lti_closed_loop_when_nothing_saturates(law: str, bank_name: str) -> None:
    bank = bank_from_registers(DEFAULTS, bank_name)
    step = 5.0
    resp = simulate_step(
        bank,
        law,  # type: ignore[arg-type]
        ts_s=TS,
        initial=0.0,
        reference=step,
        duration_s=3.0,
        pwm_limit=1e9,
        quantize=identity,
        round_pwm=identity,
    )
    lti = control.forced_response(lti_closed_loop(bank, law), resp.time_s, np.full(resp.time_s.size, step))
    np.testing.assert_allclose(resp.output, np.ravel(lti.outputs), rtol=1e-9, atol=1e-9)


def test_position_loop_has_the_errata_poles_and_step_figures() -> None:
    """docs/paper.md: poles 0.950, 0.400, -0.073 (and the observer's), rise 0.43 s, settling 0.78 s."""
    bank = bank_from_registers(DEFAULTS, "position")
    poles = np.sort_complex(control.poles(lti_closed_loop(bank, "paper")))
    for expected in (0.950, 0.400, -0.073, 0.05, 0.04, 0.001):
        assert np.min(np.abs(poles - expected)) < 2e-3, poles
    resp = simulate_step(
        bank, "paper", ts_s=TS, initial=0.0, reference=5.0, duration_s=3.0, pwm_limit=255, quantize=identity
    )
    m = step_metrics(resp.time_s, resp.output, t_step_s=0.0, initial=0.0, reference=5.0)
    assert m.rise_s == pytest.approx(0.43, abs=0.011)
    assert m.settling_s == pytest.approx(0.78, abs=0.011)


def test_a_large_step_saturates_the_pwm_and_takes_longer() -> None:
    """docs/paper.md: a 100 mm step saturates at +-255: about 0.62 s rise, 1.02 s settling."""
    bank = bank_from_registers(DEFAULTS, "position")
    resp = simulate_step(
        bank,
        "offset_free",
        ts_s=TS,
        initial=50.0,
        reference=150.0,
        duration_s=4.0,
        pwm_limit=255,
        quantize=quantize_position_mm,
    )
    assert resp.pwm.max() == 255 and np.all(np.abs(resp.pwm) <= 255)
    assert np.all(resp.pwm == np.round(resp.pwm))
    m = step_metrics(resp.time_s, resp.output, t_step_s=0.0, initial=50.0, reference=150.0)
    assert m.rise_s == pytest.approx(0.62, abs=0.021)
    assert m.settling_s == pytest.approx(1.02, abs=0.021)


def test_sensor_quantisation_follows_the_encoder_and_eq_40() -> None:
    assert quantize_position_mm(12.3456) == pytest.approx(12.35)
    # eq (40): F = 104.9074 - 0.8437 n_p, so forces read back on that grid
    f = quantize_force_n(60.0)
    n = (104.9074 - f) / 0.8437
    assert n == pytest.approx(round(n)) and abs(f - 60.0) <= 0.8437 / 2
    assert quantize_force_n(10_000.0) == pytest.approx(104.9074 + 0.8437 * 1024)


def test_rest_output_of_the_force_model_and_none_for_the_near_integrator() -> None:
    force = bank_from_registers(DEFAULTS, "force")
    gain = sum(force.b) / (1 + sum(force.a))
    assert equilibrium_output(force, 10.0) == pytest.approx(10.0 * gain)
    assert equilibrium_output(bank_from_registers(DEFAULTS, "position"), 10.0) is None
