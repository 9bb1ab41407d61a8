"""The paper's tuning procedure for one coincidence point (Section 3.1, after eq 19):
choose psi, compute the law for n = 1, 2, ..., pick the n whose closed-loop dynamics are closest to psi.

"Closest" is measured on the eigenvalues of eq (23), eig(A - B Kc), in units of the desired time constant
tau(psi) = -Ts / ln(psi): a loop that behaves like the first-order reference trajectory has one pole at psi
and every other pole fast. With lambda_psi the closed-loop pole nearest psi and lambda_other the rest,

    distance(n) = |tau(|lambda_psi|) / tau(psi) - 1| + max tau(|lambda_other|) / tau(psi),
    tau(lambda) / tau(psi) = ln(psi) / ln(lambda),

the relative error of the dominant time constant plus the slowest parasitic time constant relative to the
desired one. The output alone cannot discriminate: n = 1 makes y follow the trajectory exactly by cancelling
the model's zeros, which then appear as closed-loop poles (for eq 6, a pole at -0.73: an oscillating input);
the second term charges for that. Unstable candidates are listed but never chosen. On eq (6) with psi = 0.95
and on eq (7) with psi = 0.92 this gives the paper's n = 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.design.pfc import PfcGains, check_horizon, check_psi, pfc_gains
from bench.design.stability import pfc_eigenvalues
from bench.design.statespace import StateSpace

DESIGN_HORIZON_SEARCH_MAX: int = 20
"""The paper's procedure searches the coincidence point n = 1..this."""


@dataclass(frozen=True)
class HorizonCandidate:
    """One row of the search: the law for coincidence point n, its eq (23) poles and its distance to psi."""

    n: int
    gains: PfcGains
    poles: tuple[complex, ...]
    time_constant_error: float
    """|tau(|lambda_psi|) / tau(psi) - 1|, the dominant time constant's relative error."""
    parasitic_ratio: float
    """max tau(|lambda_other|) / tau(psi), the slowest other mode relative to the desired time constant."""
    stable: bool

    @property
    def distance(self) -> float:
        """time_constant_error + parasitic_ratio (smaller is closer to a first-order loop at psi)."""
        return self.time_constant_error + self.parasitic_ratio


@dataclass(frozen=True)
class HorizonSearch:
    """Every candidate n = 1..n_max and the chosen one (smallest distance among the stable, then n)."""

    psi: float
    candidates: tuple[HorizonCandidate, ...]
    chosen: HorizonCandidate


def time_constant_ratio(modulus: float, psi: float) -> float:
    """tau(modulus) / tau(psi) = ln(psi) / ln(modulus) for a pole of that modulus (0 for a pole at 0,
    infinite on or outside the unit circle)."""
    if modulus <= 0.0:
        return 0.0
    if modulus >= 1.0:
        return float("inf")
    return float(np.log(psi) / np.log(modulus))


def evaluate_horizon(model: StateSpace, psi: float, n: int) -> HorizonCandidate:
    """The law for coincidence point n and how close its closed loop (eq 23) comes to psi."""
    gains = pfc_gains(model, psi, n)
    poles = pfc_eigenvalues(model, gains)
    nearest = int(np.argmin(np.abs(poles - gains.psi)))
    others = np.delete(poles, nearest)
    return HorizonCandidate(
        n=gains.n,
        gains=gains,
        poles=tuple(complex(p) for p in poles),
        time_constant_error=abs(time_constant_ratio(float(abs(poles[nearest])), gains.psi) - 1.0),
        parasitic_ratio=time_constant_ratio(float(np.max(np.abs(others))), gains.psi) if others.size else 0.0,
        stable=bool(np.all(np.abs(poles) < 1.0)),
    )


def search_horizon(model: StateSpace, psi: float, n_max: int) -> HorizonSearch:
    """Steps 1-3 of the procedure: evaluate n = 1..n_max, choose the closest stable loop.

    Raises ValueError when n_max < 1 or no candidate gives a stable loop (step 4: choose another psi).
    """
    psi = check_psi(psi)
    n_max = check_horizon(n_max)
    candidates: list[HorizonCandidate] = []
    for n in range(1, n_max + 1):
        try:
            candidates.append(evaluate_horizon(model, psi, n))
        except ValueError:
            continue  # S = 0 at this n: no law, not a candidate
    stable = [cand for cand in candidates if cand.stable]
    if not stable:
        raise ValueError(
            f"no coincidence point n in 1..{n_max} gives a stable PFC loop for psi = {psi}: try another psi"
        )
    chosen = min(stable, key=lambda cand: (cand.distance, cand.n))
    return HorizonSearch(psi=psi, candidates=tuple(candidates), chosen=chosen)
