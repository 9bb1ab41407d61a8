"""design_pfc_o: refusals with reasons, and the closed-loop step response of the paper's designs."""

from __future__ import annotations

import control
import numpy as np
import pytest
from paper_design_data import FORCE_POLES, FORCE_PSI, POSITION_POLES, POSITION_PSI, TS_S

from bench.design.design import DesignRefused, design_pfc_o
from bench.design.laws import law_name, parse_law
from bench.design.response import step_response
from bench.design.stability import closed_loop_matrix
from protocol.constants import ControlLaw

PWM_LIMIT = 255.0


def make(model, psi, poles, law=ControlLaw.OFFSET_FREE, step=10.0, factor=4.0, n=2):
    return design_pfc_o(
        model,
        ts_s=TS_S,
        psi=psi,
        n=n,
        observer_poles=poles,
        law=law,
        reference_step=step,
        pwm_limit=PWM_LIMIT,
        max_first_move_factor=factor,
        unit="mm",
    )


@pytest.mark.parametrize("law", list(ControlLaw))
@pytest.mark.parametrize(("step", "rise_s", "settling_s"), [(10.0, 0.43, 0.78), (100.0, 0.62, 1.02)])
def test_position_step_matches_the_documented_figures(position_model, law, step, rise_s, settling_s) -> None:
    design = make(position_model, POSITION_PSI, POSITION_POLES, law=law, step=10.0)
    response = step_response(
        position_model,
        design.gains,
        design.k_ob_array(),
        law,
        step=step,
        n_samples=300,
        ts_s=TS_S,
        pwm_limit=PWM_LIMIT,
    )
    info = control.step_info(response.y, T=response.time_s, yfinal=step)
    assert info["RiseTime"] == pytest.approx(rise_s, abs=0.006)
    assert info["SettlingTime"] == pytest.approx(settling_s, abs=0.006)
    assert (np.max(np.abs(response.u)) >= PWM_LIMIT) == (step == 100.0)


def test_force_step_matches_the_documented_figures(force_model) -> None:
    design = make(force_model, FORCE_PSI, FORCE_POLES, step=20.0)
    response = step_response(
        force_model, design.gains, design.k_ob_array(), design.law, step=20.0, n_samples=200, ts_s=TS_S
    )
    info = control.step_info(response.y, T=response.time_s, yfinal=20.0)
    assert info["RiseTime"] == pytest.approx(0.27, abs=0.006)
    assert info["SettlingTime"] == pytest.approx(0.48, abs=0.006)


@pytest.mark.parametrize("law", list(ControlLaw))
def test_unsaturated_response_equals_the_closed_loop_state_space(force_model, law) -> None:
    """The loop simulation agrees with control.forced_response on the closed-loop matrix (r = step)."""
    design = make(force_model, FORCE_PSI, FORCE_POLES, law=law)
    big = closed_loop_matrix(force_model, design.gains, design.k_ob_array(), law)
    b = design.model.b
    input_gain = np.vstack([b, b]) * design.gains.pc  # u = Pc r + (state feedback in big)
    output = np.hstack([design.model.c, np.zeros_like(design.model.c)])
    system = control.ss(big, input_gain, output, 0, TS_S)
    steps = np.full(80, 7.5)
    expected = control.forced_response(system, U=steps).outputs
    response = step_response(
        force_model, design.gains, design.k_ob_array(), law, step=7.5, n_samples=80, ts_s=TS_S
    )
    np.testing.assert_allclose(response.y, expected, rtol=1e-9, atol=1e-12)


def test_first_move_over_the_factor_is_refused_with_the_numbers(position_model) -> None:
    with pytest.raises(DesignRefused) as excinfo:
        make(position_model, POSITION_PSI, POSITION_POLES, step=100.0, factor=4.0)
    (reason,) = excinfo.value.reasons
    assert "2336.8 PWM" in reason and "100 mm" in reason and "9.16 x" in reason
    # the same step is allowed with a larger factor
    assert make(position_model, POSITION_PSI, POSITION_POLES, step=100.0, factor=10.0).first_move.pwm == (
        pytest.approx(2336.78, abs=0.01)
    )


def test_unstable_and_too_aggressive_design_lists_every_reason() -> None:
    from bench.design.statespace import companion_form

    model = companion_form([-0.5], [1.0, -1.5])
    with pytest.raises(DesignRefused) as excinfo:
        design_pfc_o(
            model,
            ts_s=TS_S,
            psi=0.2,
            n=1,
            observer_poles=(0.1, 0.2),
            law=ControlLaw.PAPER,
            reference_step=1000.0,
            pwm_limit=PWM_LIMIT,
            max_first_move_factor=1.0,
        )
    assert len(excinfo.value.reasons) == 2
    assert "eq 23" in excinfo.value.reasons[0] and "first move" in excinfo.value.reasons[1]


def test_parse_law_names() -> None:
    assert parse_law("offset-free") is ControlLaw.OFFSET_FREE
    assert parse_law("offset_free") is ControlLaw.OFFSET_FREE
    assert parse_law("PAPER") is ControlLaw.PAPER
    assert [law_name(law) for law in ControlLaw] == ["paper", "offset_free"]
    with pytest.raises(ValueError, match="unknown control law 'pid'"):
        parse_law("pid")
