"""Fit a grid of ARX structures and select one by the paper's criteria (eq 2-5, docs/paper.md).

Per structure: on the estimation data the loss V (eq 3), FPE (eq 2, d = na + nb), AIC in the paper's form
ln[V (1 + 2d/N)] (eq 4) and MATLAB's normalised form ln V + 2d/N; on the validation data the fit of eq (5)
on a simulation of the model (MATLAB ``compare``), and the one-step-ahead fit, labelled as such (for the
position model every structure's one-step fit is near 99.9 %, which is why eq 5 uses the simulation).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from bench.identify.arx import ArxModel, aic_approx, aic_normalized, fpe, poles
from bench.identify.data import IdentData, Segment
from bench.identify.errors import DataError
from bench.identify.estimate import (
    fit_arx_segments,
    fit_arx_segments_with_bias,
    fit_over_segments,
    one_step_segments,
    simulate_segments,
)
from bench.identify.options import Criterion
from bench.identify.structures import Structure


@dataclass(frozen=True)
class StructureResult:
    """One fitted structure and its criteria."""

    structure: Structure
    model: ArxModel
    loss_v: float
    """V on the estimation data (eq 3)."""
    fpe: float
    """Eq (2) on the estimation data."""
    aic_paper: float
    """Eq (4): ln[V (1 + 2d/N)]."""
    aic_normalized: float
    """MATLAB's normalised AIC: ln V + 2d/N."""
    fit_pct: float
    """Eq (5) on the validation data, simulation (like MATLAB ``compare``)."""
    one_step_fit_pct: float
    """Eq (5) on the validation data with one-step-ahead predictions (NOT the paper's fit)."""
    n_estimation: int
    """N, regressor rows of the estimation data."""
    u_offset: float = 0.0
    """Input bias u0 estimated with the model (A y = B (u - u0)); 0 unless fitted with an intercept."""

    @property
    def poles(self) -> np.ndarray:
        """Model poles, largest modulus first."""
        return poles(self.model)

    @property
    def stable(self) -> bool:
        """All poles strictly inside the unit circle."""
        return bool(np.all(np.abs(self.poles) < 1.0))


def shift_input(data: IdentData, u_offset: float) -> IdentData:
    """The record with ``u_offset`` subtracted from the input."""
    if u_offset == 0.0:
        return data
    return replace(data, segments=tuple(Segment(u=seg.u - u_offset, y=seg.y) for seg in data.segments))


def evaluate_structure(
    estimation: IdentData, validation: IdentData, structure: Structure, *, input_bias: bool = False
) -> StructureResult:
    """Fit ``structure`` on the estimation data and compute every criterion.

    With ``input_bias`` the model has a constant term (:func:`fit_arx_segments_with_bias`), counted in d.
    """
    if input_bias:
        model, u_offset = fit_arx_segments_with_bias(estimation, structure)
    else:
        model, u_offset = fit_arx_segments(estimation, structure), 0.0
    d, n = structure.n_params + int(input_bias), model.n_samples
    shifted = shift_input(validation, u_offset)
    simulated = simulate_segments(model, shifted)
    one_step = one_step_segments(model, shifted)
    return StructureResult(
        structure=structure,
        model=model,
        loss_v=model.loss,
        fpe=fpe(model.loss, d, n),
        aic_paper=aic_approx(model.loss, d, n),
        aic_normalized=aic_normalized(model.loss, d, n),
        fit_pct=fit_over_segments(validation, simulated),
        one_step_fit_pct=fit_over_segments(validation, one_step),
        n_estimation=n,
        u_offset=u_offset,
    )


def evaluate_grid(
    estimation: IdentData, validation: IdentData, structures: Sequence[Structure], *, input_bias: bool = False
) -> list[StructureResult]:
    """:func:`evaluate_structure` for every structure (in the order given)."""
    if not structures:
        raise DataError("no ARX structure to fit: the grid is empty")
    return [evaluate_structure(estimation, validation, s, input_bias=input_bias) for s in structures]


def _key(result: StructureResult, criterion: Criterion) -> tuple[float, int]:
    value = {
        Criterion.FPE: result.fpe,
        Criterion.AIC: result.aic_normalized,
        Criterion.FIT: -result.fit_pct,
    }[criterion]
    # ties (identical values) go to the smaller model
    return (value if np.isfinite(value) else np.inf, result.structure.n_params)


def _candidates(results: Sequence[StructureResult]) -> Sequence[StructureResult]:
    """The stable results, or all of them when none is stable (the choice is then marked NOT stable)."""
    stable = [r for r in results if r.stable]
    return stable or results


def select(results: Sequence[StructureResult], criterion: Criterion = Criterion.FPE) -> StructureResult:
    """The result that ``criterion`` prefers (smallest FPE / AIC, largest fit; ties to fewer parameters)
    among the STABLE structures: the paper accepts a model only when "all the poles ... lie within the unit
    circle", so an unstable structure stays in the table with its verdict but is not chosen. Only when no
    structure is stable is the best unstable one returned (its ``stable`` is False, and design refuses it).
    The two AIC forms rank models identically at our N (docs/paper.md), the normalised one is used."""
    if not results:
        raise DataError("nothing to select from: no structure was fitted")
    return min(_candidates(results), key=lambda r: _key(r, criterion))


def picks(results: Sequence[StructureResult]) -> dict[str, Structure]:
    """The structure each criterion picks among the stable structures (as :func:`select`), keyed fpe,
    aic_paper, aic_normalized and fit."""
    pool = _candidates(results)
    return {
        "fpe": min(pool, key=lambda r: (r.fpe, r.structure.n_params)).structure,
        "aic_paper": min(pool, key=lambda r: (r.aic_paper, r.structure.n_params)).structure,
        "aic_normalized": min(pool, key=lambda r: (r.aic_normalized, r.structure.n_params)).structure,
        "fit": min(pool, key=lambda r: (-r.fit_pct, r.structure.n_params)).structure,
    }
