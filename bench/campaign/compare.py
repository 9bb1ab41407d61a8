"""Two results folders of the same campaign, compared sample by sample and verdict by verdict.

What shows that two ways of running a campaign agree (the Python and the C plant, two firmwares): for every
run both folders hold, each recorded sample's position and force side by side (the same tick in both, since
a lockstep campaign is deterministic), counted within one encoder count (0.01 mm) and within one force ADC
count (eq 40's 0.8437 N); and every verdict of both ``summary.json`` files (each scorecard check, each
statement, each run's status), listed where they differ. A run or sample one folder lacks counts as a
disagreement, never as agreement.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench.campaign.layout import RUNS_DIR
from bench.report.runs import load_run
from protocol.constants import FORCE_ADC_SLOPE_N, POSITION_COUNT_MM

_ROUNDING = 1e-9
"""Slack on the tolerances: the recorded values are counts decoded to mm and N, compared as floats."""


@dataclass(frozen=True)
class RunAgreement:
    """One run's samples in two folders."""

    run: str
    """The database's path under ``runs/`` (``<column>/<experiment>.r<k>.db``)."""
    samples: int
    """The longer of the two runs' sample counts (a sample one of them lacks is a disagreement)."""
    position_within: int
    """Samples whose positions differ by at most one encoder count."""
    force_within: int
    """Samples whose forces differ by at most one ADC count."""
    max_position_mm: float
    max_force_n: float


@dataclass(frozen=True)
class Agreement:
    """Every run and verdict of two results folders (module docstring)."""

    runs: tuple[RunAgreement, ...]
    verdicts: int
    """Verdicts compared (the union of both summaries' keys)."""
    differing_verdicts: tuple[tuple[str, Any, Any], ...]
    """(key, verdict in the first folder, in the second) wherever they differ."""

    @property
    def samples(self) -> int:
        return sum(r.samples for r in self.runs)

    @property
    def position_share(self) -> float:
        """Share of all samples within one encoder count."""
        return sum(r.position_within for r in self.runs) / self.samples if self.samples else 0.0

    @property
    def force_share(self) -> float:
        """Share of all samples within one force ADC count."""
        return sum(r.force_within for r in self.runs) / self.samples if self.samples else 0.0

    @property
    def max_position_mm(self) -> float:
        return max((r.max_position_mm for r in self.runs), default=0.0)

    @property
    def max_force_n(self) -> float:
        return max((r.max_force_n for r in self.runs), default=0.0)


def verdicts(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Every verdict of a campaign's ``summary.json``: each scorecard check (``fidelity``), each statement
    and each run's status, by a key naming it."""
    out: dict[str, Any] = {}
    for check in summary.get("fidelity", []):
        out[f"check {check['key']}"] = check.get("passed")
    for statement in summary.get("statements", []):
        out[f"statement {statement['text']}"] = statement.get("holds")
    for key, run in summary.get("runs", {}).items():
        out[f"run {key}"] = run.get("status")
    return out


def compare_runs(a: Path, b: Path, name: str = "") -> RunAgreement:
    """The samples of run database ``a`` against those of ``b`` (module docstring), ``name`` naming the run
    (default: ``a``'s file name)."""
    run_a, run_b = load_run(a), load_run(b)
    n = min(len(run_a.position_mm), len(run_b.position_mm))
    total = max(len(run_a.position_mm), len(run_b.position_mm))
    dx = np.abs(run_a.position_mm[:n] - run_b.position_mm[:n])
    df = np.abs(run_a.force_n[:n] - run_b.force_n[:n])
    return RunAgreement(
        run=name or a.name,
        samples=total,
        position_within=int(np.count_nonzero(dx <= POSITION_COUNT_MM + _ROUNDING)),
        force_within=int(np.count_nonzero(df <= FORCE_ADC_SLOPE_N + _ROUNDING)),
        max_position_mm=float(dx.max(initial=0.0)),
        max_force_n=float(df.max(initial=0.0)),
    )


def _databases(root: Path) -> dict[str, Path]:
    """The run databases of a results folder by their path under ``runs/`` (earlier attempts left out)."""
    runs = root / RUNS_DIR
    return {
        p.relative_to(runs).as_posix(): p
        for p in sorted(runs.glob("*/*.db"))
        if ".interrupted-" not in p.name
    }


def compare_results(a: Path, b: Path) -> Agreement:
    """Results folder ``a`` against ``b``: every run either holds, and every verdict (module docstring).
    A run only one of them holds counts its samples as disagreeing."""
    dbs_a, dbs_b = _databases(a), _databases(b)
    runs = []
    for name in sorted(dbs_a.keys() | dbs_b.keys()):
        if name in dbs_a and name in dbs_b:
            runs.append(compare_runs(dbs_a[name], dbs_b[name], name))
        else:
            only = load_run(dbs_a.get(name) or dbs_b[name])
            runs.append(RunAgreement(name, len(only.position_mm), 0, 0, float("inf"), float("inf")))
    va = verdicts(json.loads((a / "summary.json").read_text()))
    vb = verdicts(json.loads((b / "summary.json").read_text()))
    differing = tuple(
        (k, va.get(k), vb.get(k)) for k in sorted(va.keys() | vb.keys()) if va.get(k) != vb.get(k)
    )
    return Agreement(tuple(runs), len(va.keys() | vb.keys()), differing)
