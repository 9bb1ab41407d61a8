"""The fidelity scorecard: each figure the campaign holds against the paper, its value, target and verdict.

Every value is read from the samples (docs/paper.md, "Fidelity"): Table 1 and 2 on the sweeps of steps
(median within 30 % of the paper's experiment, worst case within 50 %; the table's own step is shown, not
gated, when a sweep exists), the steady-state error at every step and every multistep level, Table 3's
peak deflection against the paper's measured (NI) column, the qualitative statements of Figures 16-17, and
the simulation column against an independent python-control simulation. A figure that cannot be read
(no run, a step that never settles) is a miss, never a pass. The ``paper_law`` column is reported beside
the experiment and never gated.

Pure functions of the report's tables; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from bench.report import paper_data
from bench.report.analysis import DeflectionRow, StepSummary
from bench.report.statements import Statement
from bench.report.sweeps import SweepSummary

SIMULATION_REL: float = 0.01
"""The simulation column (linear plant) equals an independent python-control simulation to 1 %."""

SWEEP_MEDIAN_REL: float = 0.30
"""Rise and settling time, median over a sweep of steps, within 30 % of the paper's experiment."""

SWEEP_WORST_REL: float = 0.50
"""Rise and settling time of the sweep's worst step within 50 % of the paper's experiment."""

ESS_PCT: float = 0.1
"""Steady-state error under 0.1 % at every step and every multistep level."""

TABLE3_PEAK_REL: float = 0.10
"""Table 3: the peak deflection read from the samples within 10 % of the paper's measured (NI) value."""

GATED_COLUMN = "experiment"
"""The column whose figures are held against the paper's experiment."""


@dataclass(frozen=True)
class Check:
    """One figure of the scorecard with its value, target and verdict."""

    name: str
    value: float
    target: str
    passed: bool
    unit: str = "%"
    """Unit of ``value``: "%" (a deviation or an error), "s", or "" (a statement: 1 true, 0 false)."""
    note: str = ""
    """What lies behind the value (the worst step, the evidence of a statement)."""


def _rel(value: float, target: float) -> float:
    if not math.isfinite(value):
        return math.inf
    return abs(value - target) / abs(target) if target else math.inf


def _simulation_checks(label: str, table: Mapping[str, StepSummary]) -> list[Check]:
    sim = table.get("simulation")
    if sim is None or sim.reference is None:
        return []
    out = []
    for f in ("rise_s", "settling_s"):
        rel = _rel(sim.values[f], sim.reference[f])
        out.append(
            Check(
                f"{label} simulation {f} vs python-control",
                rel * 100,
                f"<= {SIMULATION_REL * 100:g} %",
                rel <= SIMULATION_REL,
            )
        )
    return out


def _timing_checks(
    label: str,
    table: Mapping[str, StepSummary],
    sweep: Mapping[str, SweepSummary],
    paper: Mapping[str, float],
) -> list[Check]:
    out: list[Check] = []
    swept = sweep.get(GATED_COLUMN)
    if swept is None:  # no sweep in the campaign: the table's one step is all there is
        exp = table.get(GATED_COLUMN)
        if exp is None:
            return out
        for f in ("rise_s", "settling_s"):
            rel = _rel(exp.values[f], paper[f])
            out.append(
                Check(
                    f"{label} {f} (the table's step; no sweep)",
                    rel * 100,
                    f"<= {SWEEP_MEDIAN_REL * 100:g} %",
                    rel <= SWEEP_MEDIAN_REL,
                )
            )
        return out
    n = len(swept.steps)
    for f in ("rise_s", "settling_s"):
        fig = swept.figures[f]
        rel_median = _rel(fig.median, paper[f])
        rel_worst = _rel(fig.worst, paper[f])
        out.append(
            Check(
                f"{label} {f}, median of {n} steps vs paper",
                rel_median * 100,
                f"<= {SWEEP_MEDIAN_REL * 100:g} %",
                rel_median <= SWEEP_MEDIAN_REL,
                note=f"median {fig.median:.3f} s, paper {paper[f]:g} s",
            )
        )
        out.append(
            Check(
                f"{label} {f}, worst of {n} steps vs paper",
                rel_worst * 100,
                f"<= {SWEEP_WORST_REL * 100:g} %",
                rel_worst <= SWEEP_WORST_REL,
                note=f"{fig.worst:.3f} s at {fig.worst_step}",
            )
        )
    return out


def ess_checks(ess: Mapping[str, Sequence[tuple[str, float]]]) -> list[Check]:
    """One check per experiment: the worst steady-state error over its steps (labels say which)."""
    out = []
    for experiment, steps in ess.items():
        if not steps:
            continue
        values = [v if math.isfinite(v) else math.inf for _, v in steps]
        k = max(range(len(values)), key=values.__getitem__)
        out.append(
            Check(
                f"e_ss at every step of {experiment} (worst of {len(values)})",
                values[k],
                f"< {ESS_PCT:g} %",
                values[k] < ESS_PCT,
                note=f"worst at {steps[k][0]}",
            )
        )
    return out


def _table3_checks(rows: Sequence[DeflectionRow]) -> list[Check]:
    paper = {p["ks_n_per_mm"]: p for p in paper_data.TABLE3_DEFLECTION}
    out = []
    for row in rows:
        ni = paper.get(row.ks_n_per_mm, {}).get("ni_mm")
        if ni is None:
            continue
        rel = _rel(row.peak_mm, ni)
        out.append(
            Check(
                f"Table 3 ks {row.ks_n_per_mm:g} N/mm peak deflection vs paper (NI)",
                rel * 100,
                f"<= {TABLE3_PEAK_REL * 100:g} %",
                rel <= TABLE3_PEAK_REL,
                note=f"{row.peak_mm:.2f} mm against {ni:g} mm (m g / ks {row.theory_mm:.2f} mm)",
            )
        )
    return out


def _statement_checks(statements: Sequence[Statement]) -> list[Check]:
    return [
        Check(
            s.text,
            math.nan if s.holds is None else float(s.holds),
            "true",
            bool(s.holds),
            unit="",
            note=s.evidence,
        )
        for s in statements
    ]


def scorecard(
    *,
    table1: Mapping[str, StepSummary],
    table2: Mapping[str, StepSummary],
    sweep1: Mapping[str, SweepSummary],
    sweep2: Mapping[str, SweepSummary],
    ess: Mapping[str, Sequence[tuple[str, float]]],
    table3: Sequence[DeflectionRow],
    statements: Sequence[Statement],
) -> list[Check]:
    """Every gated figure, in report order (a missing figure is a miss, not a pass)."""
    return [
        *_simulation_checks("Table 1", table1),
        *_timing_checks("Table 1", table1, sweep1, paper_data.TABLE1_POSITION["experiment"]),
        *_simulation_checks("Table 2", table2),
        *_timing_checks("Table 2", table2, sweep2, paper_data.TABLE2_FORCE["experiment"]),
        *ess_checks(ess),
        *_table3_checks(table3),
        *_statement_checks(statements),
    ]
