"""The observer gain by pole placement: K_ob = place(A^T, C^T, poles)^T (eq 33, docs/paper.md, Observer).

The observer is eq (20): x_hat(k+1) = A x_hat(k) + B u(k) + K_ob (y(k) - C x_hat(k)); its error obeys
eq (21), x~(k+1) = (A - K_ob C) x~(k), whose eigenvalues (eq 22) are the chosen poles.

The placement is scipy's Tits-Yang algorithm called exactly as ``control.place`` calls it (the gains are
the same to the bit), without python-control: importing it imports matplotlib, and the numerics stay free
of plotting.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from scipy.signal import place_poles

from bench.design.statespace import StateSpace


def check_observer_poles(poles: Sequence[complex], order: int) -> np.ndarray:
    """Validate the requested observer poles: one per state, inside the unit circle, complex ones in
    conjugate pairs, none repeated (single-output placement cannot give a pole multiplicity above 1)."""
    arr = np.asarray(list(poles), dtype=complex).ravel()
    if arr.size != order:
        raise ValueError(
            f"observer poles: {arr.size} given, the model has {order} states (need one per state)"
        )
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"observer poles are not all finite: {arr.tolist()}")
    outside = [p for p in arr if abs(p) >= 1.0]
    if outside:
        shown = ", ".join(f"{p.real:g}" if p.imag == 0 else f"{complex(p):g}" for p in outside)
        raise ValueError(f"observer poles {shown} are not inside the unit circle: the observer would diverge")
    if not np.allclose(np.sort_complex(arr), np.sort_complex(arr.conj())):
        raise ValueError(f"observer poles {arr.tolist()}: complex poles must come in conjugate pairs")
    if len({complex(round(p.real, 12), round(p.imag, 12)) for p in arr}) != arr.size:
        raise ValueError(f"observer poles {arr.tolist()} repeat a pole: place() needs distinct poles")
    return arr


def observability_rank(model: StateSpace) -> int:
    """Rank of the observability matrix [C; CA; ...; C A^(N-1)]."""
    rows = [model.c]
    for _ in range(model.order - 1):
        rows.append(rows[-1] @ model.a)
    return int(np.linalg.matrix_rank(np.vstack(rows)))


def observer_gain(model: StateSpace, poles: Sequence[complex]) -> np.ndarray:
    """K_ob (N,) with eig(A - K_ob C) = poles (eq 22), by pole placement on the dual system (eq 33).

    Raises ValueError for invalid poles or an unobservable model (A and B share a factor).
    """
    arr = check_observer_poles(poles, model.order)
    if observability_rank(model) < model.order:
        raise ValueError(
            "model is not observable (its A and B polynomials share a root): no gain places every pole"
        )
    dual_a = np.array(model.a.T, dtype=float)
    dual_b = np.array(model.c.T, dtype=float)
    gain = place_poles(dual_a, dual_b, np.atleast_1d(np.squeeze(arr)), method="YT").gain_matrix
    return np.asarray(gain, dtype=float).reshape(-1)
