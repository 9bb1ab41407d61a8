"""The companion-form state space of an ARX model, eq (35) as corrected in docs/paper.md.

For y(k) = z^-nk B(z^-1) / A(z^-1) u(k) with A = 1 + a1 z^-1 + ... + a_na z^-na and
B = b1 + b2 z^-1 + ... (so that for nk = 1, z^-1 B = b1 z^-1 + b2 z^-2 + b3 z^-3, exactly eq 6 and 7):

    A_ss = [[-a1, -a2, ..., -aN], [1, 0, ..., 0], [0, 1, ..., 0], ...],  B_ss = [1, 0, ..., 0]^T,
    C_ss = [c1, ..., cN] with c_j the coefficient of z^-j in z^-nk B(z^-1),

N = max(na, nk + nb - 1). Built explicitly, never through ``control.tf2ss`` (whose realization changes when
slycot is installed). D = 0: the model must be strictly proper (nk >= 1) for a predictive law.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class StateSpace:
    """x(k+1) = a x(k) + b u(k), y(k) = c x(k) (eq 8 with D = 0); a (N, N), b (N, 1), c (1, N)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @property
    def order(self) -> int:
        """Number of states N."""
        return int(self.a.shape[0])


def _coefficients(name: str, values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(values, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError(f"model {name} coefficients are empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"model {name} coefficients are not all finite: {arr.tolist()}")
    return arr


def companion_form(a: Sequence[float], b: Sequence[float], nk: int = 1) -> StateSpace:
    """The state space of eq (35) for A = 1 + a1 z^-1 + ..., B as above and input delay nk >= 1.

    Raises ValueError naming the problem for nk < 1 (not strictly proper), empty or non-finite coefficients,
    or an all-zero B (the input has no effect).
    """
    a_arr = _coefficients("A (a1..a_na)", a)
    b_arr = _coefficients("B (b1..b_nb)", b)
    if nk < 1:
        raise ValueError(f"model delay nk = {nk}: a predictive law needs a strictly proper model (nk >= 1)")
    if not np.any(b_arr):
        raise ValueError("model B coefficients are all zero: the input has no effect on the output")
    order = max(a_arr.size, nk + b_arr.size - 1)
    a_ss = np.zeros((order, order))
    a_ss[0, : a_arr.size] = -a_arr
    a_ss[1:, :-1] = np.eye(order - 1)
    b_ss = np.zeros((order, 1))
    b_ss[0, 0] = 1.0
    c_ss = np.zeros((1, order))
    c_ss[0, nk - 1 : nk - 1 + b_arr.size] = b_arr
    return StateSpace(a=a_ss, b=b_ss, c=c_ss)
