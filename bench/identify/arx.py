"""ARX identification the paper's way (MATLAB ``arx`` / ``compare`` semantics), in pure numpy.

Model, eq (1) with [na nb nk] as in MATLAB (docs/paper.md):
    y(k) + a1 y(k-1) + ... + a_na y(k-na) = b1 u(k-nk) + ... + b_nb u(k-nk-nb+1) + e(k)
so "3-3-1" gives B(z^-1) = b1 z^-1 + b2 z^-2 + b3 z^-3, exactly the form of eq (6) and (7).

Criteria (docs/paper.md, Identification criteria): loss V = e^T e / N of the one-step prediction residuals
(eq 3), FPE = V (1 + d/N) / (1 - d/N) with d = na + nb (eq 2), AIC in the paper's form ln[V (1 + 2d/N)]
(eq 4) and in current MATLAB's normalised form ln V + 2d/N, and the fit of eq (5),
100 (1 - ||y_hat - y|| / ||y - mean(y)||),
computed on a *simulation* of the model like MATLAB's ``compare`` (docs/paper.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import signal

from bench.identify.errors import ConstantOutput

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ArxModel:
    """An identified ARX model of eq (1) with its estimation statistics."""

    a: FloatArray
    """a1..a_na (A(z^-1) = 1 + a1 z^-1 + ... )."""
    b: FloatArray
    """b1..b_nb (B(z^-1) = b1 z^-nk + b2 z^-(nk+1) + ...)."""
    nk: int
    """Input delay in samples."""
    loss: float
    """V, mean squared one-step residual on the estimation data (eq 3)."""
    n_samples: int
    """N, number of residuals (regression rows)."""

    @property
    def na(self) -> int:
        """Number of A coefficients."""
        return int(self.a.size)

    @property
    def nb(self) -> int:
        """Number of B coefficients."""
        return int(self.b.size)

    @property
    def n_params(self) -> int:
        """d = na + nb, the number of estimated parameters (docs/paper.md, eq 2)."""
        return self.na + self.nb

    @property
    def num(self) -> FloatArray:
        """Numerator in powers of z^-1, [0]*nk + b (for ``scipy.signal.lfilter`` / ``control.tf``)."""
        return np.concatenate([np.zeros(self.nk), self.b])

    @property
    def den(self) -> FloatArray:
        """Denominator in powers of z^-1, [1, a1, ..., a_na]."""
        return np.concatenate([[1.0], self.a])

    @property
    def fpe(self) -> float:
        """Akaike's final prediction error, eq (2) with d = na + nb."""
        return fpe(self.loss, self.n_params, self.n_samples)


def _check_orders(na: int, nb: int, nk: int) -> None:
    if na < 0 or nb < 1 or nk < 0:
        raise ValueError(f"ARX orders must have na >= 0, nb >= 1, nk >= 0; got [{na} {nb} {nk}]")


def _as_signals(y: npt.ArrayLike, u: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    y_arr = np.asarray(y, dtype=float).ravel()
    u_arr = np.asarray(u, dtype=float).ravel()
    if y_arr.shape != u_arr.shape:
        raise ValueError(f"y and u must have the same length, got {y_arr.size} and {u_arr.size}")
    if not (np.all(np.isfinite(y_arr)) and np.all(np.isfinite(u_arr))):
        raise ValueError("y and u must be finite")
    return y_arr, u_arr


def arx_regressors(
    y: npt.ArrayLike, u: npt.ArrayLike, na: int, nb: int, nk: int
) -> tuple[FloatArray, FloatArray]:
    """Regression matrix Phi and target Y of eq (1): Y = Phi theta, theta = [a1..a_na, b1..b_nb].

    Row for sample k (k = n0..N-1, n0 = max(na, nk + nb - 1)):
    [-y(k-1) .. -y(k-na), u(k-nk) .. u(k-nk-nb+1)]. Built by slicing (no loop over samples).
    """
    _check_orders(na, nb, nk)
    y_arr, u_arr = _as_signals(y, u)
    n = y_arr.size
    n0 = max(na, nk + nb - 1)
    if n - n0 <= na + nb:
        raise ValueError(f"{n} samples are too few for an ARX [{na} {nb} {nk}] fit")
    rows = n - n0
    cols = [-y_arr[n0 - i : n - i] for i in range(1, na + 1)]
    cols += [u_arr[n0 - nk - j : n - nk - j] for j in range(nb)]
    phi = np.column_stack(cols) if cols else np.empty((rows, 0))
    return phi, y_arr[n0:]


def fit_arx(y: npt.ArrayLike, u: npt.ArrayLike, na: int = 3, nb: int = 3, nk: int = 1) -> ArxModel:
    """Least-squares ARX [na nb nk] estimate of eq (1) (MATLAB ``arx`` with zero-free initial rows)."""
    phi, target = arx_regressors(y, u, na, nb, nk)
    theta, *_ = np.linalg.lstsq(phi, target, rcond=None)
    residuals = target - phi @ theta
    return ArxModel(
        a=theta[:na].copy(), b=theta[na:].copy(), nk=nk, loss=loss_v(residuals), n_samples=target.size
    )


def predict_one_step(model: ArxModel, y: npt.ArrayLike, u: npt.ArrayLike) -> FloatArray:
    """One-step-ahead prediction y_hat(k | k-1) of eq (1) for k = n0..N-1 (n0 as in arx_regressors)."""
    phi, _ = arx_regressors(y, u, model.na, model.nb, model.nk)
    return phi @ np.concatenate([model.a, model.b])


def simulate(model: ArxModel, u: npt.ArrayLike, y_init: npt.ArrayLike | None = None) -> FloatArray:
    """Simulated output of the model for input ``u`` (no measured output fed back), as MATLAB ``sim``.

    ``y_init`` optionally gives the measured outputs before the first sample's dynamics: the first
    max(na, nk + nb - 1) samples of the result are taken from it (with ``u``'s own first samples as
    past inputs), then the model runs on its own. Without it the model starts at rest at zero.
    """
    u_arr = np.asarray(u, dtype=float).ravel()
    num, den = model.num, model.den
    if y_init is None:
        return signal.lfilter(num, den, u_arr)
    y0 = np.asarray(y_init, dtype=float).ravel()
    n0 = max(model.na, model.nk + model.nb - 1)
    if y0.size < n0:
        raise ValueError(f"y_init must hold at least {n0} samples, got {y0.size}")
    head = y0[:n0]
    zi = signal.lfiltic(num, den, head[::-1], u_arr[:n0][::-1])
    tail, _ = signal.lfilter(num, den, u_arr[n0:], zi=zi)
    return np.concatenate([head, tail])


def fit_percent(y: npt.ArrayLike, y_hat: npt.ArrayLike) -> float:
    """Eq (5): fit = 100 (1 - ||y_hat - y|| / ||y - mean(y)||) in percent."""
    y_arr = np.asarray(y, dtype=float).ravel()
    yh = np.asarray(y_hat, dtype=float).ravel()
    if y_arr.shape != yh.shape:
        raise ValueError(f"y and y_hat must have the same length, got {y_arr.size} and {yh.size}")
    spread = np.linalg.norm(y_arr - y_arr.mean())
    if spread == 0.0:
        raise ConstantOutput(
            "fit is undefined for a constant y: the output never moves in the validation data (a rod held at "
            "an end stop, or an input that never leaves the valves' dead zone)"
        )
    return float(100.0 * (1.0 - np.linalg.norm(yh - y_arr) / spread))


def compare(model: ArxModel, y: npt.ArrayLike, u: npt.ArrayLike) -> tuple[FloatArray, float]:
    """MATLAB-``compare``-style validation: simulate from the measured first samples; (y_sim, fit %)."""
    y_arr, u_arr = _as_signals(y, u)
    y_sim = simulate(model, u_arr, y_init=y_arr)
    return y_sim, fit_percent(y_arr, y_sim)


def loss_v(residuals: npt.ArrayLike) -> float:
    """Eq (3): loss V = e^T e / N (docs/paper.md: the first printed form is a typo)."""
    e = np.asarray(residuals, dtype=float).ravel()
    if e.size == 0:
        raise ValueError("loss of an empty residual vector")
    return float(e @ e / e.size)


def fpe(loss: float, n_params: int, n_samples: int) -> float:
    """Eq (2): FPE = V (1 + d/N) / (1 - d/N), d = na + nb (docs/paper.md)."""
    if n_samples <= n_params:
        raise ValueError(f"FPE needs N > d, got N = {n_samples}, d = {n_params}")
    r = n_params / n_samples
    return float(loss * (1.0 + r) / (1.0 - r))


def aic_approx(loss: float, n_params: int, n_samples: int) -> float:
    """Eq (4), the paper's (old MATLAB) form: AIC = ln[V (1 + 2d/N)]."""
    return float(np.log(loss * (1.0 + 2.0 * n_params / n_samples)))


def aic_normalized(loss: float, n_params: int, n_samples: int) -> float:
    """Current MATLAB normalised AIC: ln V + 2d/N (docs/paper.md: report both)."""
    return float(np.log(loss) + 2.0 * n_params / n_samples)


def poles(model: ArxModel) -> FloatArray:
    """Poles of the model: roots of z^na + a1 z^(na-1) + ... + a_na, sorted by decreasing magnitude."""
    roots = np.roots(model.den)
    return roots[np.argsort(-np.abs(roots))]


def dc_gain(model: ArxModel) -> float:
    """Static gain B(1) / A(1) (e.g. N per PWM count for the force model, eq 7)."""
    a1 = float(np.sum(model.den))
    if a1 == 0.0:
        raise ValueError("the model has a pole at z = 1: its DC gain is infinite (use velocity_gain)")
    return float(np.sum(model.b) / a1)


def velocity_gain(model: ArxModel) -> float:
    """Velocity gain of a near-integrating position model: B(1) / A'(1), with A = (1 - p z^-1) A'.

    p is the pole nearest to z = 1; A' is A with that pole divided out, so the result is the output
    change per sample per unit input in steady motion (0.0061 mm/sample/count for eq 6).
    """
    p = poles(model)
    p_int = p[np.argmin(np.abs(p - 1.0))]
    rest = np.delete(p, np.argmin(np.abs(p - 1.0)))
    a_rest = np.real(np.poly(rest)) if rest.size else np.array([1.0])
    if abs(p_int.imag) > 1e-9:
        raise ValueError("the pole nearest z = 1 is complex: the model is not near-integrating")
    return float(np.sum(model.b) / np.sum(a_rest))
