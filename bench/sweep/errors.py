"""The errors of a sweep: a bad sweep file, a missing optional dependency, a nominal run that fails."""

from __future__ import annotations

import importlib

from bench.errors import BenchError, UsageError
from bench.tomlfile import FileKeyError

SWEEP_EXTRA = "sweep"
"""The optional dependencies the sweep commands need: ``pip install 'pneumo-hil[sweep]'``."""


class SweepError(FileKeyError):
    """A sweep file (or sweep directory) cannot be used; nothing has been written (``key``: e.g.
    ``parameter[2].high``, the third ``[[parameter]]`` table's)."""


class MissingExtra(UsageError):
    """A module of the ``sweep`` extra is not installed."""

    def __init__(self, module: str) -> None:
        self.module = module
        super().__init__(
            f"the sweep commands need the '{SWEEP_EXTRA}' extra ({module} is not installed): "
            f"python3 -m pip install 'pneumo-hil[{SWEEP_EXTRA}]' (or: python3 -m pip install "
            f"'dask[distributed]' pyarrow)"
        )


class NominalRunFailed(BenchError):
    """The base campaign, unvaried, did not complete: the sweep has no reference and does not start."""


def require(module: str) -> None:
    """Import ``module`` (a dependency of the ``sweep`` extra) or raise :class:`MissingExtra`."""

    try:
        importlib.import_module(module)
    except ImportError:
        raise MissingExtra(module) from None
