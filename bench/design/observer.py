"""The observer gain by pole placement: K_ob = place(A^T, C^T, poles)^T (eq 33, docs/paper.md, Observer).

The observer is eq (20): x_hat(k+1) = A x_hat(k) + B u(k) + K_ob (y(k) - C x_hat(k)); its error obeys
eq (21), x~(k+1) = (A - K_ob C) x~(k), whose eigenvalues (eq 22) are the chosen poles.

With one output the gain that places N distinct poles is unique, and Ackermann's formula gives it in closed
form: K_ob = phi(A) O^-1 e_N, with phi the polynomial whose roots are the poles and O = [C; CA; ...;
C A^(N-1)] the observability matrix. It is computed with numpy alone: the placement of ``control.place``
(scipy's Tits-Yang, ``scipy.signal.place_poles``) gives the same gain (tests/design compares them), but
importing scipy.signal takes longer than validating a whole campaign, whose designed banks need this.
"""

from __future__ import annotations

from collections.abc import Sequence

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
        shown = ", ".join(f"{p.real:g}" if p.imag == 0 else f"{complex(p):g}" for p in outside)
        raise ValueError(f"observer poles {shown} are not inside the unit circle: the observer would diverge")
    if not np.allclose(np.sort_complex(arr), np.sort_complex(arr.conj())):
        raise ValueError(f"observer poles {arr.tolist()}: complex poles must come in conjugate pairs")
    if len({complex(round(p.real, 12), round(p.imag, 12)) for p in arr}) != arr.size:
        raise ValueError(f"observer poles {arr.tolist()} repeat a pole: place() needs distinct poles")
    return arr


def observability_matrix(model: StateSpace) -> np.ndarray:
    """The observability matrix [C; CA; ...; C A^(N-1)] (N, N)."""
    rows = [np.asarray(model.c, dtype=float).reshape(1, -1)]
    for _ in range(model.order - 1):
        rows.append(rows[-1] @ model.a)
    return np.vstack(rows)


def observability_rank(model: StateSpace) -> int:
    """Rank of the observability matrix [C; CA; ...; C A^(N-1)]."""
    return int(np.linalg.matrix_rank(observability_matrix(model)))


def observer_gain(model: StateSpace, poles: Sequence[complex]) -> np.ndarray:
    """K_ob (N,) with eig(A - K_ob C) = poles (eq 22), by pole placement on the dual system (eq 33).

    Raises ValueError for invalid poles or an unobservable model (A and B share a factor).
    """
    arr = check_observer_poles(poles, model.order)
    if observability_rank(model) < model.order:
        raise ValueError(
            "model is not observable (its A and B polynomials share a root): no gain places every pole"
        )
    a = np.asarray(model.a, dtype=float)
    phi = np.real(np.poly(arr))  # z^N + p1 z^(N-1) + ... + pN: real, the poles coming in conjugate pairs
    phi_a = np.zeros_like(a)
    for coefficient in phi:  # Horner: phi(A) = (((A + p1 I) A + p2 I) A + ...)
        phi_a = phi_a @ a + coefficient * np.eye(model.order)
    last = np.zeros(model.order)
    last[-1] = 1.0
    return np.asarray(phi_a @ np.linalg.solve(observability_matrix(model), last), dtype=float)
