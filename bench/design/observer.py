"""The observer gain by pole placement: K_ob = place(A^T, C^T, poles)^T (eq 33, docs/paper.md, Observer).

The observer is eq (20): x_hat(k+1) = A x_hat(k) + B u(k) + K_ob (y(k) - C x_hat(k)); its error obeys
eq (21), x~(k+1) = (A - K_ob C) x~(k), whose eigenvalues (eq 22) are the chosen poles.
"""

from __future__ import annotations

from collections.abc import Sequence

import control
import numpy as np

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
        raise ValueError(
            f"observer poles {outside} are not inside the unit circle: the observer would diverge"
        )
    if not np.allclose(np.sort_complex(arr), np.sort_complex(arr.conj())):
        raise ValueError(f"observer poles {arr.tolist()}: complex poles must come in conjugate pairs")
    if len({complex(round(p.real, 12), round(p.imag, 12)) for p in arr}) != arr.size:
        raise ValueError(f"observer poles {arr.tolist()} repeat a pole: place() needs distinct poles")
    return arr


def observability_rank(model: StateSpace) -> int:
    """Rank of the observability matrix [C; CA; ...; C A^(N-1)]."""
    return int(np.linalg.matrix_rank(control.obsv(model.a, model.c)))


def observer_gain(model: StateSpace, poles: Sequence[complex]) -> np.ndarray:
    """K_ob (N,) with eig(A - K_ob C) = poles (eq 22), by ``control.place`` on the dual system (eq 33).

    Raises ValueError for invalid poles or an unobservable model (A and B share a factor).
    """
    arr = check_observer_poles(poles, model.order)
    if observability_rank(model) < model.order:
        raise ValueError(
            "model is not observable (its A and B polynomials share a root): no gain places every pole"
        )
    gain = control.place(model.a.T, model.c.T, arr)
    return np.asarray(gain, dtype=float).reshape(-1)
