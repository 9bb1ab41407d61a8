"""PFC gains for one coincidence point n (eq 11, 15-19; eq 30 corrected in docs/paper.md "PFC law").

With the input held constant over the horizon (u(k+i) = u(k)), eq (11) gives the prediction
y(k+n) = C A^n x + S u with S = C (I + A + ... + A^(n-1)) B. Setting it equal to the reference trajectory of
eq (15), w(k+n) = r - (r - y_k) psi^n, with y_k replaced by C x (eq 16-18) gives the law of eq (19):

    u = Pc r - Kc x,   Kc = (C A^n - psi^n C) / S,   Pc = (1 - psi^n) / S,

which for n = 2 is the corrected eq (30): Kc = (C A^2 - psi^2 C) / (CB + CAB), Pc = (1 - psi^2)/(CB + CAB).

The offset-free (independent-model) variant runs the model open loop, x_m(k+1) = A x_m + B u, adds the
mismatch d = y - C x_m to the prediction, and gives u = (w(k+n) - C A^n x_m - d) / S
= Pc (r - y) - Km x_m with Km = Kc - Pc C = (C A^n - C) / S: the same Kc and Pc, another law.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bench.design.statespace import StateSpace


@dataclass(frozen=True)
class PfcGains:
    """The gains of eq (19) for one coincidence point: u = pc r - kc x (paper law)."""

    n: int
    psi: float
    s: float
    """Predicted output change at k+n per unit of constant input, S = C (I + ... + A^(n-1)) B."""
    kc: tuple[float, ...]
    pc: float

    def kc_array(self) -> np.ndarray:
        """kc as a (1, N) row."""
        return np.asarray(self.kc, dtype=float).reshape(1, -1)

    def independent_model_gain(self, c: np.ndarray) -> np.ndarray:
        """Km = Kc - Pc C (1, N), the model-state gain of the offset-free law u = Pc (r - y) - Km x_m."""
        return self.kc_array() - self.pc * np.asarray(c, dtype=float).reshape(1, -1)


def check_psi(psi: float) -> float:
    """psi of eq (15) must lie strictly between 0 and 1; returns it as float."""
    value = float(psi)
    if not (np.isfinite(value) and 0.0 < value < 1.0):
        raise ValueError(f"psi = {psi!r}: the reference trajectory's pole must satisfy 0 < psi < 1 (eq 15)")
    return value


def check_horizon(n: int) -> int:
    """The coincidence point n must be an integer >= 1."""
    if isinstance(n, bool) or int(n) != n or n < 1:
        raise ValueError(f"coincidence point n = {n!r}: must be an integer >= 1 (eq 16)")
    return int(n)


def step_gain(model: StateSpace, n: int) -> float:
    """S = C (I + A + ... + A^(n-1)) B, the output at k+n per unit input held from k (eq 11)."""
    n = check_horizon(n)
    total = np.zeros_like(model.b)
    power_b = model.b.copy()
    for _ in range(n):
        total += power_b
        power_b = model.a @ power_b
    return float((model.c @ total).item())


def pfc_gains(model: StateSpace, psi: float, n: int) -> PfcGains:
    """Kc and Pc of eq (19) (docs/paper.md form) for coincidence point n and trajectory pole psi.

    Raises ValueError when psi or n is out of range or S = 0 (the input cannot move y(k+n)).
    """
    psi = check_psi(psi)
    n = check_horizon(n)
    s = step_gain(model, n)
    scale = float(np.max(np.abs(model.c))) * n
    if not np.isfinite(s) or abs(s) <= np.finfo(float).eps * scale:
        raise ValueError(f"coincidence point n = {n}: predicted step gain S = {s!r} is zero, no law exists")
    c_an = model.c @ np.linalg.matrix_power(model.a, n)
    kc = (c_an - psi**n * model.c) / s
    pc = (1.0 - psi**n) / s
    return PfcGains(n=n, psi=psi, s=s, kc=tuple(float(v) for v in kc.ravel()), pc=float(pc))
