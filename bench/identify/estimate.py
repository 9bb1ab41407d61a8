"""ARX least squares over one or more contiguous segments, fast enough for 10^6 samples (eq 1-3, 5).

Builds on :mod:`bench.identify.arx` (its regressor of eq 1, its :class:`ArxModel`, loss and simulation) and
adds what a bench record needs: several segments (a record split at telemetry gaps contributes each
segment's own regressor rows, never a row spanning a gap), an optional constant term, and speed. The
normal equations Phi^T Phi theta = Phi^T Y are accumulated per segment from lagged inner products of the
signals (Phi is never built: its columns are shifted views of y and u) and solved by Cholesky. When
cond(Phi^T Phi) says they may lose accuracy, the solution is refined once with the exact residual
(semi-normal equations with one step of iterative refinement, Bjorck 1996, section 2.5), which recovers
least-squares accuracy unless Phi is very ill-conditioned; then, or for rank-deficient problems, the fit
falls back to ``numpy.linalg.lstsq`` on the stacked rows.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from bench.identify.arx import ArxModel, arx_regressors, fit_percent, loss_v, simulate
from bench.identify.data import IdentData, check_fittable, max_lag
from bench.identify.errors import DataError
from bench.identify.structures import Structure

ARX_NORMAL_EQUATIONS_ERROR: float = 1e-10
"""ARX normal equations: relative error bound cond(Phi^T Phi) eps below which the solution is used as it
is; above it one step of iterative refinement with the exact residual is taken."""

ARX_REFINEMENT_TOLERANCE: float = 1e-6
"""ARX normal equations: a refinement step larger than this fraction of the estimate means Phi is too
ill-conditioned for them, and the fit falls back to ``numpy.linalg.lstsq``."""


class _Lagged:
    """The regressor of eq (1) for one segment as views of its signals, never copied into a matrix:
    column i is sign_i * view_i (-y(k-i) for the A part, u(k-nk-j) for the B part, 1 for a constant)."""

    def __init__(self, y: np.ndarray, u: np.ndarray, structure: Structure, intercept: bool) -> None:
        na, nb, nk = structure.na, structure.nb, structure.nk
        n0 = max_lag(na, nb, nk)
        n = y.size
        self.views: list[np.ndarray] = [y[n0 - i : n - i] for i in range(1, na + 1)]
        self.views += [u[n0 - nk - j : n - nk - j] for j in range(nb)]
        self.signs = [-1.0] * na + [1.0] * nb
        if intercept:
            self.views.append(np.ones(n - n0))
            self.signs.append(1.0)
        self.target = y[n0:]
        self.y, self.u, self.structure, self.intercept = y, u, structure, intercept

    def gram(self) -> np.ndarray:
        """Phi^T Phi from the lagged inner products (each a BLAS dot product of two views)."""
        m = len(self.views)
        out = np.empty((m, m))
        for i in range(m):
            for j in range(i, m):
                out[i, j] = out[j, i] = self.signs[i] * self.signs[j] * float(self.views[i] @ self.views[j])
        return out

    def project(self, vector: np.ndarray) -> np.ndarray:
        """Phi^T vector."""
        return np.array(
            [sign * float(view @ vector) for sign, view in zip(self.signs, self.views, strict=True)]
        )

    def residual(self, theta: np.ndarray) -> np.ndarray:
        """target - Phi theta, accumulated column by column in one reused buffer."""
        out = self.target.copy()
        tmp = np.empty_like(out)
        for coef, sign, view in zip(theta, self.signs, self.views, strict=True):
            np.multiply(view, coef * sign, out=tmp)
            out -= tmp
        return out

    def matrix(self) -> tuple[np.ndarray, np.ndarray]:
        """Phi and Y as arrays (only for the lstsq fallback)."""
        phi, target = arx_regressors(self.y, self.u, self.structure.na, self.structure.nb, self.structure.nk)
        if self.intercept:
            phi = np.column_stack([phi, np.ones(target.size)])
        return phi, target


def _blocks(data: IdentData, structure: Structure, intercept: bool) -> list[_Lagged]:
    need = max_lag(structure.na, structure.nb, structure.nk) + structure.n_params + 1
    return [_Lagged(seg.y, seg.u, structure, intercept) for seg in data.segments if len(seg) >= need]


def _lstsq(blocks: list[_Lagged], structure: Structure, n_params: int) -> np.ndarray:
    matrices = [block.matrix() for block in blocks]
    phi = np.vstack([p for p, _ in matrices])
    target = np.concatenate([t for _, t in matrices])
    theta, _, rank, _ = np.linalg.lstsq(phi, target, rcond=None)
    if rank < n_params:
        raise DataError(
            f"structure {structure}: the regressors have rank {rank} < {n_params} parameters: the input "
            "does not excite enough frequencies to determine every parameter (choose a smaller structure)"
        )
    return theta


def _solve(blocks: list[_Lagged], structure: Structure, n_params: int) -> tuple[np.ndarray, np.ndarray]:
    """Normal equations accumulated over the blocks, Cholesky; one refinement step with the exact residual
    when cond(Phi^T Phi) eps could exceed the accuracy wanted; lstsq when that fails. (theta, residuals)."""
    gram = sum(block.gram() for block in blocks)
    rhs = sum(block.project(block.target) for block in blocks)
    try:
        factor = scipy.linalg.cho_factor(gram, check_finite=False)
        theta = scipy.linalg.cho_solve(factor, rhs, check_finite=False)
        residuals = [block.residual(theta) for block in blocks]
        if np.linalg.cond(gram) * np.finfo(float).eps <= ARX_NORMAL_EQUATIONS_ERROR and np.all(
            np.isfinite(theta)
        ):
            return theta, np.concatenate(residuals)
        correction = scipy.linalg.cho_solve(
            factor,
            sum(block.project(r) for block, r in zip(blocks, residuals, strict=True)),
            check_finite=False,
        )
        theta = theta + correction
        scale = max(float(np.linalg.norm(theta)), np.finfo(float).tiny)
        if np.all(np.isfinite(theta)) and np.linalg.norm(correction) <= ARX_REFINEMENT_TOLERANCE * scale:
            return theta, np.concatenate([block.residual(theta) for block in blocks])
    except (np.linalg.LinAlgError, ValueError):
        pass
    theta = _lstsq(blocks, structure, n_params)
    return theta, np.concatenate([block.residual(theta) for block in blocks])


def _fit(data: IdentData, structure: Structure, intercept: bool) -> tuple[ArxModel, float]:
    check_fittable(data, structure.na, structure.nb, structure.nk)
    blocks = _blocks(data, structure, intercept)
    if not blocks:
        raise DataError(f"structure {structure}: no segment is long enough to give regressor rows")
    n_params = structure.n_params + int(intercept)
    theta, residuals = _solve(blocks, structure, n_params)
    na, nb = structure.na, structure.nb
    model = ArxModel(
        a=theta[:na].copy(),
        b=theta[na : na + nb].copy(),
        nk=structure.nk,
        loss=loss_v(residuals),
        n_samples=residuals.size,
    )
    if not intercept:
        return model, 0.0
    gain = float(np.sum(model.b))
    if gain == 0.0:
        raise DataError(f"structure {structure}: B(1) = 0, the input bias of the intercept is undefined")
    return model, -float(theta[-1]) / gain


def fit_arx_segments(data: IdentData, structure: Structure) -> ArxModel:
    """Least-squares ARX estimate of eq (1) for ``structure`` on every segment of ``data``.

    Raises DataError for data the structure cannot be fitted to (see :func:`check_fittable`) or
    regressors of deficient rank.
    """
    return _fit(data, structure, intercept=False)[0]


def fit_arx_segments_with_bias(data: IdentData, structure: Structure) -> tuple[ArxModel, float]:
    """Eq (1) with a constant term, A y = B u + c, written as A y = B (u - u0): (model, u0 in PWM).

    The operating point of a plant whose rest position is not 0 (the linear plant of eq 6 rests where it
    started; a real cylinder's valves leak and its extend and retract speeds differ) is then estimated
    with the model instead of being guessed from the record.
    """
    return _fit(data, structure, intercept=True)


def simulate_segments(model: ArxModel, data: IdentData) -> list[np.ndarray]:
    """MATLAB-``compare``-style simulation of every segment: the first max(na, nk + nb - 1) samples are the
    measured ones, then the model runs on the input alone (eq 5's y_hat)."""
    lag = max_lag(model.na, model.nb, model.nk)
    out: list[np.ndarray] = []
    for seg in data.segments:
        if len(seg) <= lag:
            out.append(seg.y.copy())
        else:
            out.append(simulate(model, seg.u, y_init=seg.y))
    return out


def one_step_segments(model: ArxModel, data: IdentData) -> list[np.ndarray]:
    """One-step-ahead predictions y_hat(k | k-1) of eq (1) per segment; the first max(na, nk + nb - 1)
    samples (no full regressor yet) are the measured ones, so the arrays align with the segments."""
    lag = max_lag(model.na, model.nb, model.nk)
    theta = np.concatenate([model.a, model.b])
    out: list[np.ndarray] = []
    for seg in data.segments:
        pred = seg.y.copy()
        if len(seg) > lag:
            cols = [-seg.y[lag - i : len(seg) - i] for i in range(1, model.na + 1)]
            cols += [seg.u[lag - model.nk - j : len(seg) - model.nk - j] for j in range(model.nb)]
            pred[lag:] = np.column_stack(cols) @ theta
        out.append(pred)
    return out


def fit_over_segments(data: IdentData, predicted: list[np.ndarray]) -> float:
    """Eq (5) over all segments at once: 100 (1 - ||y_hat - y|| / ||y - mean(y)||) on the joined samples."""
    y = np.concatenate([seg.y for seg in data.segments])
    return fit_percent(y, np.concatenate(predicted))
