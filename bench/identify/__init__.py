"""System identification (pure numerics): ARX least squares, simulation and the paper's criteria, eq (1)-(5).

Arrays and dataclasses in and out (the record :class:`~bench.identify.data.IdentData`, the selection
:class:`~bench.identify.pipeline.Identification`, the model file's content
:class:`~bench.identify.model_file.ModelFile`); loading records, running excitations on a board and writing
files are :mod:`bench.workflows`', the report :mod:`bench.report.identification`'s.
"""

from __future__ import annotations

import importlib
from typing import Any

_NAMES = (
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
)
"""The names re-exported from :mod:`bench.identify.arx`, imported on first use: the package's light
modules (the options the command line builds its arguments from) must not pull in scipy."""

__all__ = list(_NAMES)


def __getattr__(name: str) -> Any:  # PEP 562: a lazy re-export
    if name not in _NAMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module("bench.identify.arx"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_NAMES})
