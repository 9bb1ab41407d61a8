"""The companion form of eq (35) realises the ARX difference equation of eq (1)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from paper_design_data import POSITION_A, POSITION_B
from scipy.signal import lfilter

from bench.design.statespace import companion_form


def simulate(model, u: np.ndarray) -> np.ndarray:
    x = np.zeros(model.order)
    out = np.empty(u.size)
    for k, uk in enumerate(u):
        out[k] = float(model.c[0] @ x)
        x = model.a @ x + model.b[:, 0] * uk
    return out


def test_eq35_matrices_are_the_documented_layout() -> None:
    model = companion_form(POSITION_A, POSITION_B)
    np.testing.assert_array_equal(model.a[0], -np.asarray(POSITION_A))
    np.testing.assert_array_equal(model.a[1:], [[1, 0, 0], [0, 1, 0]])
    np.testing.assert_array_equal(model.b[:, 0], [1, 0, 0])
    np.testing.assert_array_equal(model.c[0], POSITION_B)


coefficient = st.floats(min_value=-0.9, max_value=0.9, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(
    a=st.lists(coefficient, min_size=1, max_size=4),
    b=st.lists(st.floats(min_value=-2, max_value=2, allow_nan=False), min_size=1, max_size=4).filter(
        lambda b: any(abs(v) > 1e-3 for v in b)
    ),
    nk=st.integers(min_value=1, max_value=3),
)
def test_companion_form_reproduces_the_arx_difference_equation(
    a: list[float], b: list[float], nk: int
) -> None:
    rng = np.random.default_rng(1)
    u = rng.normal(size=60)
    numerator = np.concatenate((np.zeros(nk), b))  # z^-nk (b1 + b2 z^-1 + ...)
    expected = lfilter(numerator, np.concatenate(([1.0], a)), u)
    np.testing.assert_allclose(simulate(companion_form(a, b, nk), u), expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize(
    ("a", "b", "nk", "message"),
    [
        ([0.5], [1.0], 0, "strictly proper"),
        ([], [1.0], 1, "A \\(a1..a_na\\) coefficients are empty"),
        ([0.5], [0.0, 0.0], 1, "all zero"),
        ([np.nan], [1.0], 1, "not all finite"),
    ],
)
def test_invalid_models_are_refused_by_name(a, b, nk, message) -> None:
    with pytest.raises(ValueError, match=message):
        companion_form(a, b, nk)
