"""System identification (pure numerics): ARX least squares, simulation and the paper's criteria, eq (1)-(5).

Arrays and dataclasses in and out (the record :class:`~bench.identify.data.IdentData`, the selection
:class:`~bench.identify.pipeline.Identification`, the model file's content
:class:`~bench.identify.model_file.ModelFile`); loading records, running excitations on a board and writing
files are :mod:`bench.workflows`', the report :mod:`bench.report.identification`'s.
"""

from __future__ import annotations

from bench.identify.arx import (
    ArxModel,
    aic_approx,
    aic_normalized,
    arx_regressors,
    compare,
    dc_gain,
    fit_arx,
    fit_percent,
    fpe,
    loss_v,
    poles,
    predict_one_step,
    simulate,
    velocity_gain,
)

__all__ = [
    "ArxModel",
    "aic_approx",
    "aic_normalized",
    "arx_regressors",
    "compare",
    "dc_gain",
    "fit_arx",
    "fit_percent",
    "fpe",
    "loss_v",
    "poles",
    "predict_one_step",
    "simulate",
    "velocity_gain",
]
