"""Observer gain (eq 33), closed-loop eigenvalues (eq 22, 23) and the verdict."""

from __future__ import annotations

import numpy as np
import pytest
from paper_design_data import (
    COMPLIANCE_POLES,
    FORCE_POLES,
    FORCE_PSI,
    POSITION_N,
    POSITION_POLES,
    POSITION_PSI,
)

from bench.design.observer import observer_gain
from bench.design.pfc import pfc_gains
from bench.design.stability import assess_stability, closed_loop_matrix, observer_eigenvalues
from bench.design.statespace import companion_form
from protocol.constants import ControlLaw


def test_observer_gain_places_the_poles_and_matches_independent_numbers(position_model, force_model) -> None:
    for model, poles, expected in (
        (position_model, POSITION_POLES, [1112.11882, 348.698805, -778.198869]),
        (force_model, FORCE_POLES, [5.62000061, 3.17579151, -1.0375201]),
        (force_model, COMPLIANCE_POLES, [5.76367229, 3.38621731, 0.01270341]),
    ):
        k_ob = observer_gain(model, poles)
        np.testing.assert_allclose(np.sort(observer_eigenvalues(model, k_ob).real), np.sort(poles), atol=1e-9)
        np.testing.assert_allclose(k_ob, expected, rtol=1e-7, atol=1e-8)


def test_complex_observer_poles_are_placed(force_model) -> None:
    poles = [0.3 + 0.2j, 0.3 - 0.2j, 0.1]
    eig = observer_eigenvalues(force_model, observer_gain(force_model, poles))
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(np.asarray(poles)), atol=1e-9)


@pytest.mark.parametrize(
    ("poles", "message"),
    [
        ((0.1, 0.2), "2 given, the model has 3 states"),
        ((0.1, 0.2, 1.0), "not inside the unit circle"),
        ((0.1, 0.2 + 0.1j, 0.3), "conjugate pairs"),
        ((0.1, 0.1, 0.3), "repeat"),
    ],
)
def test_bad_observer_poles_are_refused(position_model, poles, message) -> None:
    with pytest.raises(ValueError, match=message):
        observer_gain(position_model, poles)


def test_unobservable_model_is_refused() -> None:
    # A = (1 - 0.5 z^-1)(1 - 0.2 z^-1), B = 1 - 0.5 z^-1: the factor cancels
    model = companion_form(np.poly([0.5, 0.2])[1:], [1.0, -0.5])
    with pytest.raises(ValueError, match="not observable"):
        observer_gain(model, (0.1, 0.2))


def test_paper_position_design_has_the_documented_poles(position_model) -> None:
    gains = pfc_gains(position_model, POSITION_PSI, POSITION_N)
    k_ob = observer_gain(position_model, POSITION_POLES)
    verdict = assess_stability(position_model, gains, k_ob, ControlLaw.PAPER)
    assert verdict.stable and not verdict.reasons
    np.testing.assert_allclose(sorted(p.real for p in verdict.pfc), [-0.073, 0.400, 0.950], atol=5e-4)
    np.testing.assert_allclose(sorted(p.real for p in verdict.observer), sorted(POSITION_POLES), atol=1e-9)


@pytest.mark.parametrize("law", list(ControlLaw))
def test_full_closed_loop_is_the_union_of_both_sets(force_model, law) -> None:
    """Separation: the 6-state loop of plant + estimator + law has exactly the eq (22)/(23) eigenvalues."""
    gains = pfc_gains(force_model, FORCE_PSI, 2)
    k_ob = observer_gain(force_model, FORCE_POLES)
    verdict = assess_stability(force_model, gains, k_ob, law)
    full = np.linalg.eigvals(closed_loop_matrix(force_model, gains, k_ob, law))
    expected = np.asarray([*verdict.pfc, *verdict.observer])
    np.testing.assert_allclose(np.sort_complex(full), np.sort_complex(expected), atol=1e-6)


def test_offset_free_law_is_refused_on_an_unstable_model() -> None:
    # an integrator pole pushed just above 1, as least squares does on the position data
    model = companion_form(np.poly([1.001, 0.7, 0.2])[1:], [0.001269, 0.0004517, -0.0003498])
    gains = pfc_gains(model, POSITION_PSI, 2)
    k_ob = observer_gain(model, POSITION_POLES)
    assert assess_stability(model, gains, k_ob, ControlLaw.PAPER).stable
    verdict = assess_stability(model, gains, k_ob, ControlLaw.OFFSET_FREE)
    assert not verdict.stable
    assert "independent model" in verdict.reasons[0] and "1.001" in verdict.reasons[0]


def test_an_unstable_pfc_loop_is_reported() -> None:
    model = companion_form([-0.5], [1.0, -1.5])  # non-minimum phase; n = 1 cancels the zero at 1.5
    gains = pfc_gains(model, 0.8, 1)
    verdict = assess_stability(model, gains, observer_gain(model, (0.1, 0.2)), ControlLaw.PAPER)
    assert not verdict.stable
    assert verdict.max_modulus == pytest.approx(1.5, rel=1e-9)
    assert "eq 23" in verdict.reasons[0]


def test_observer_gain_is_the_gain_scipy_places() -> None:
    # the placement is Ackermann's formula in numpy; control.place (scipy's Tits-Yang) is the reference
    from scipy.signal import place_poles

    rng = np.random.default_rng(7)
    for _ in range(200):
        model = companion_form(np.poly(rng.uniform(-0.95, 0.99, 3))[1:], rng.normal(size=3))
        poles = np.sort(rng.uniform(-0.9, 0.9, 3))
        reference = place_poles(model.a.T, model.c.T, poles, method="YT").gain_matrix.ravel()
        np.testing.assert_allclose(observer_gain(model, poles), reference, rtol=1e-6, atol=1e-9)
