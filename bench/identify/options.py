"""The vocabulary of identification options (no numerics here, so the command line imports it cheaply)."""

from __future__ import annotations

from enum import StrEnum

IDENT_DETRENDS: tuple[str, ...] = ("none", "initial", "mean", "bias")
"""Operating-point treatments ``identify --detrend`` accepts (see :mod:`bench.identify.options`)."""

IDENT_CRITERIA: tuple[str, ...] = ("fpe", "aic", "fit")
"""Selection criteria ``identify --select`` accepts: smallest FPE, smallest AIC, largest simulation fit."""


class Criterion(StrEnum):
    """What picks the model: smallest FPE (the paper's first), smallest AIC, or largest simulation fit."""

    FPE = "fpe"
    AIC = "aic"
    FIT = "fit"


if tuple(c.value for c in Criterion) != IDENT_CRITERIA:
    raise ValueError(f"bench.constants.IDENT_CRITERIA {IDENT_CRITERIA} differ from the Criterion names")


DETRENDS: tuple[str, ...] = IDENT_DETRENDS
"""Operating-point removal before fitting: ``none``; ``initial`` subtracts the first output sample (a record
that starts at rest with the valves closed, u = 0); ``mean`` subtracts the means of input and output
(MATLAB ``detrend(data, 0)``: a PRBS around an operating point, the force model); ``bias`` removes nothing
beforehand and estimates an input bias with each model instead (a constant term in eq 1: the position
model, whose rest position and extend/retract asymmetry no record statistic gives)."""
