"""What an experiment kind is: its declared parameters, their cross-checks, its plan builder, and how the
campaign report shows its runs.

A kind is one module in ``bench/experiments/kinds/`` that defines its :class:`ExperimentKind` objects and
lists them in a module-level ``KINDS`` tuple; the catalogue (``bench.experiments.kinds``) finds it there.
Adding a kind is writing that one file: its parameters (``bench.experiments.params``), its plan over device
time (``bench.experiments.plan``), and its report (``bench.report.kinds``: a summary of each run, a line for
the runs table, its figures).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

from bench.experiments.params import ParamSpec
from bench.experiments.plan import Plan
from bench.report.kinds import GENERIC_REPORT, KindReport

Params = Mapping[str, Any]
"""Validated parameters of one run (a sweep already resolved to one value)."""


@dataclass(frozen=True, slots=True)
class ExperimentKind:
    """One kind of experiment of the paper's set (``kind = "..."`` in a campaign file)."""

    name: str
    doc: str
    params: Mapping[str, ParamSpec]
    build: Callable[[Params], Plan]
    """The plan over device time for one run with these parameters."""
    check: Callable[[Params], None]
    """Cross-parameter checks; raises :class:`bench.experiments.params.ParamError` naming the key."""
    quantity: str
    """What the kind controls and is measured on: ``"position"``, ``"force"`` or ``"excitation"``."""
    report: KindReport = GENERIC_REPORT
    """How the campaign report summarises, describes and draws the kind's runs."""
