"""Errors of identification: data that cannot be fitted, each with a message naming what is wrong."""

from __future__ import annotations

from bench.errors import BenchError, UsageError


class DataError(UsageError):
    """The data cannot be used for the fit asked for (NaN, constant input, too short, bad column...)."""


class TelemetryGapError(DataError):
    """The record has lost samples; a fit across them would be wrong. Split the record there instead."""


class ConstantOutput(DataError, ValueError):
    """The output never changes where a fit is measured: eq (5) divides by its spread."""


class ExcitationError(BenchError):
    """An identification run on a board tripped a fault or carried the rod out of its soft limits: a device
    problem (exit 1), said with the run, where the rod went and what to try, instead of a fault left
    latched for the next run to find."""
