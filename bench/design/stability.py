"""Closed-loop eigenvalues of a PFC-O design and a stability verdict (eq 21-23, docs/paper.md, Observer).

Eq (22), det(lambda I - (A - K_ob C)) = 0, gives the observer's eigenvalues and eq (23),
det(lambda I - (A - B Kc)) = 0, the PFC loop's (the sentence after eq 23 swaps the two). With a perfect
model the closed loop of plant + observer + law has exactly the union of both sets (separation). The
offset-free variant's internal model runs open loop, so its second set is eig(A) itself: that law is only
internally stable for a stable model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bench.design.pfc import PfcGains
from bench.design.statespace import StateSpace
from protocol.constants import ControlLaw


def observer_eigenvalues(model: StateSpace, k_ob: np.ndarray) -> np.ndarray:
    """Roots of eq (22): eig(A - K_ob C)."""
    return np.linalg.eigvals(model.a - np.asarray(k_ob, dtype=float).reshape(-1, 1) @ model.c)


def pfc_eigenvalues(model: StateSpace, gains: PfcGains) -> np.ndarray:
    """Roots of eq (23): eig(A - B Kc)."""
    return np.linalg.eigvals(model.a - model.b @ gains.kc_array())


def closed_loop_matrix(model: StateSpace, gains: PfcGains, k_ob: np.ndarray, law: ControlLaw) -> np.ndarray:
    """The (2N, 2N) matrix of plant state x and estimator state (x_hat or x_m) in closed loop, r = 0.

    Paper law: u = -Kc x_hat; x_hat(k+1) = A x_hat + B u + K_ob (C x - C x_hat) (eq 20).
    Offset-free: u = -Pc C x - Km x_m; x_m(k+1) = A x_m + B u (no output injection).
    """
    a, b, c = model.a, model.b, model.c
    kc = gains.kc_array()
    if law is ControlLaw.PAPER:
        k = np.asarray(k_ob, dtype=float).reshape(-1, 1)
        top = np.hstack([a, -b @ kc])
        bottom = np.hstack([k @ c, a - b @ kc - k @ c])
    else:
        km = gains.independent_model_gain(c)
        top = np.hstack([a - gains.pc * b @ c, -b @ km])
        bottom = np.hstack([-gains.pc * b @ c, a - b @ km])
    return np.vstack([top, bottom])


@dataclass(frozen=True)
class StabilityVerdict:
    """Eigenvalues of eq (22) and (23) (and of the internal model for the offset-free law) and the verdict."""

    law: ControlLaw
    observer: tuple[complex, ...]
    """eq (22) for the paper law; for the offset-free law the open-loop model eig(A) (it has no injection)."""
    pfc: tuple[complex, ...]
    """eq (23): eig(A - B Kc)."""
    stable: bool
    reasons: tuple[str, ...] = field(default=())

    @property
    def max_modulus(self) -> float:
        """Largest |lambda| over both sets (< 1 for a stable loop)."""
        return float(max(abs(v) for v in (*self.observer, *self.pfc)))


def _sorted(values: np.ndarray) -> tuple[complex, ...]:
    return tuple(complex(v) for v in sorted(values, key=lambda z: (-abs(z), z.real, z.imag)))


def assess_stability(
    model: StateSpace, gains: PfcGains, k_ob: np.ndarray, law: ControlLaw
) -> StabilityVerdict:
    """The verdict: stable when every eigenvalue of both sets lies strictly inside the unit circle."""
    pfc = pfc_eigenvalues(model, gains)
    if law is ControlLaw.PAPER:
        estimator = observer_eigenvalues(model, k_ob)
        estimator_name = "observer (eq 22)"
    else:
        estimator = np.linalg.eigvals(model.a)
        estimator_name = "independent model (open-loop A, offset-free law)"
    reasons: list[str] = []
    for name, values in (("PFC loop (eq 23)", pfc), (estimator_name, estimator)):
        bad = [complex(v) for v in values if abs(v) >= 1.0]
        if bad:
            shown = ", ".join(f"{v.real:.4g}{v.imag:+.4g}j (|.|={abs(v):.4f})" for v in bad)
            reasons.append(f"{name} has eigenvalues on or outside the unit circle: {shown}")
    return StabilityVerdict(
        law=law, observer=_sorted(estimator), pfc=_sorted(pfc), stable=not reasons, reasons=tuple(reasons)
    )
