"""PFC gains (eq 15-19, eq 30 corrected) and the coincidence-point search."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paper_design_data import FORCE_PSI, POSITION_PSI

from bench.design.horizon import search_horizon
from bench.design.pfc import pfc_gains, step_gain
from bench.design.statespace import companion_form


def predict_held(model, x: np.ndarray, u: float, n: int) -> float:
    """y(k+n) by stepping the model n times with u held (eq 11), no closed forms."""
    for _ in range(n):
        x = model.a @ x + model.b[:, 0] * u
    return float(model.c[0] @ x)


def test_n2_gains_match_the_corrected_eq30(position_model) -> None:
    a, b, c = position_model.a, position_model.b, position_model.c
    gains = pfc_gains(position_model, POSITION_PSI, 2)
    denominator = (c @ b + c @ a @ b).item()
    np.testing.assert_allclose(
        gains.kc, ((c @ a @ a - POSITION_PSI**2 * c) / denominator).ravel(), rtol=1e-12
    )
    assert gains.pc == pytest.approx((1 - POSITION_PSI**2) / denominator, rel=1e-12)
    # numbers computed independently of this code (docs/paper.md, PFC law)
    assert gains.s == pytest.approx(0.004172408, rel=1e-9)
    np.testing.assert_allclose(gains.kc, [0.65456249, -0.80822697, 0.1853994], rtol=1e-7)
    assert gains.pc == pytest.approx(23.3678010, rel=1e-8)


def test_force_gains_match_independent_numbers(force_model) -> None:
    gains = pfc_gains(force_model, FORCE_PSI, 2)
    np.testing.assert_allclose(gains.kc, [0.3145017, -0.17483978, -0.06644283], rtol=1e-6)
    assert gains.pc == pytest.approx(1.35421360, rel=1e-8)


stable_pole = st.floats(min_value=-0.95, max_value=0.95, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(
    poles=st.lists(stable_pole, min_size=3, max_size=3),
    b=st.lists(st.floats(min_value=0.01, max_value=1.0), min_size=3, max_size=3),
    psi=st.floats(min_value=0.05, max_value=0.99),
    n=st.integers(min_value=1, max_value=12),
    r=st.floats(min_value=-100, max_value=100),
    state=st.lists(st.floats(min_value=-10, max_value=10), min_size=3, max_size=3),
)
def test_law_puts_the_prediction_on_the_reference_trajectory(poles, b, psi, n, r, state) -> None:
    """Eq (16)-(18): with u = Pc r - Kc x held, y(k+n) = r - (r - C x) psi^n, for any n and model."""
    a = np.poly(poles)[1:]
    model = companion_form(a, b)
    x = np.asarray(state)
    try:
        gains = pfc_gains(model, psi, n)
    except ValueError:
        return  # S = 0 for this n: refused, nothing to check
    u = gains.pc * r - float(gains.kc_array()[0] @ x)
    y_k = float(model.c[0] @ x)
    target = r - (r - y_k) * psi**n
    assert predict_held(model, x, u, n) == pytest.approx(target, rel=1e-7, abs=1e-7 * (1 + abs(r)))


def test_step_gain_is_the_sum_of_markov_parameters(position_model) -> None:
    u = np.ones(5)
    x = np.zeros(3)
    for k in range(5):
        x = position_model.a @ x + position_model.b[:, 0] * u[k]
        assert step_gain(position_model, k + 1) == pytest.approx(float(position_model.c[0] @ x), rel=1e-12)


@pytest.mark.parametrize(
    ("psi", "n", "message"), [(1.0, 2, "0 < psi < 1"), (0.0, 2, "psi"), (0.9, 0, ">= 1")]
)
def test_bad_parameters_are_named(position_model, psi, n, message) -> None:
    with pytest.raises(ValueError, match=message):
        pfc_gains(position_model, psi, n)


def test_zero_step_gain_is_refused() -> None:
    model = companion_form([0.0, 0.0, 0.0], [0.0, 0.0, 1.0])  # pure delay of 3: y(k+1), y(k+2) ignore u(k)
    with pytest.raises(ValueError, match="S = 0"):
        pfc_gains(model, 0.9, 2)
    assert pfc_gains(model, 0.9, 3).s == pytest.approx(1.0)


def test_search_picks_the_papers_horizon_for_both_models(position_model, force_model) -> None:
    for model, psi in ((position_model, POSITION_PSI), (force_model, FORCE_PSI)):
        search = search_horizon(model, psi, 20)
        assert search.chosen.n == 2
        assert [cand.n for cand in search.candidates] == list(range(1, 21))
        # n = 1 cancels the model's zeros: its output tracks psi exactly, yet a zero becomes a pole
        first = search.candidates[0]
        zeros = np.roots(model.c[0])
        for z in zeros:
            assert np.min(np.abs(np.asarray(first.poles) - z)) < 1e-6
        assert first.distance > search.chosen.distance


def test_search_never_chooses_an_unstable_loop() -> None:
    # non-minimum-phase zero at 1.5: n = 1 cancels it with an unstable closed-loop pole
    model = companion_form([-0.5], [1.0, -1.5])
    search = search_horizon(model, 0.8, 6)
    assert not search.candidates[0].stable
    assert search.chosen.stable and search.chosen.n > 1
