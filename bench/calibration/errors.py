"""Errors of the valve calibration, each with a message that says what was measured and what to check."""

from __future__ import annotations

from bench.errors import BenchError, UsageError


class CalibrationError(BenchError):
    """A measurement on the board gave no usable result (the valve never opened, the rod never crossed the
    measuring window, probes disagree, the rod came too near a soft limit). The board is at fault or not set
    up for the procedure, not the command line: the command exits 1."""


class ModelError(UsageError):
    """The model given for the knee rule cannot be used (not a near-integrating position model of eq (6)'s
    kind, a bad file): the command exits 2 before it touches the board."""


class GeometryError(UsageError):
    """The board's soft limits leave too little stroke for the procedure (checked before anything moves)."""


class CalibrationFileError(UsageError):
    """A calibration file (TOML/JSON) that cannot be applied: not one, or a register value out of range."""
