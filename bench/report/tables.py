"""The paper's Tables 1-3 with the paper's columns beside ours, the sweeps, the steady-state errors, the
statements of Figures 16-17 and the scorecard, as tables."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from bench.report import paper_data
from bench.report.analysis import DeflectionRow, StepSummary
from bench.report.document import Table
from bench.report.scorecard import Check
from bench.report.statements import Statement
from bench.report.sweeps import SweepSummary

STEP_ROWS: tuple[tuple[str, str, str], ...] = (
    ("Settling time (T_S)", "settling_s", "s"),
    ("Rise time (T_R)", "rise_s", "s"),
    ("Percent steady state error (%e_ss)", "ess_pct", "%"),
    ("Overshoot", "overshoot_pct", "%"),
)
"""Rows of Tables 1 and 2: the paper's three, then overshoot (the paper reports none)."""

COLUMN_TITLES: dict[str, str] = {
    "simulation": "simulation (linear plant)",
    "experiment": "experiment",
    "paper_law": "paper law (not gated)",
}
"""How the report names each result column."""


def fmt(value: float | None, unit: str = "", digits: int = 3) -> str:
    """A number for a table cell; ``n/a`` for a missing or NaN one, ``never`` for +inf (did not happen)."""
    if value is None or math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "never"
    text = f"{value:.{digits}f}"
    return f"{text} {unit}".strip()


def step_table(
    caption: str, ours: Mapping[str, StepSummary], paper: Mapping[str, Mapping[str, float]]
) -> Table:
    """Table 1 or 2 (the table's step): paper and ours (simulation), python-control, paper and ours
    (experiment), and the paper law column when the campaign ran it."""
    sim = ours.get("simulation")
    exp = ours.get("experiment")
    law = ours.get("paper_law")
    rows = []
    for label, key, unit in STEP_ROWS:
        digits = 4 if unit == "s" else 3
        row = [
            label,
            fmt(paper["simulation"].get(key), unit, digits) if key in paper["simulation"] else "-",
            fmt(sim.values[key] if sim else None, unit, digits),
            fmt(sim.reference[key] if sim and sim.reference else None, unit, digits),
            fmt(paper["experiment"].get(key), unit, digits) if key in paper["experiment"] else "-",
            fmt(exp.values[key] if exp else None, unit, digits),
        ]
        if law is not None:
            row.append(fmt(law.values[key], unit, digits))
        rows.append(tuple(row))
    headers = [
        "Specification",
        "Paper: simulation",
        "Ours: simulation (linear plant)",
        "python-control reference",
        "Paper: experiment",
        "Ours: experiment",
    ]
    if law is not None:
        headers.append("Ours: paper law (not gated)")
    return Table(tuple(headers), tuple(rows), caption)


def sweep_table(caption: str, sweeps: Mapping[str, SweepSummary], unit: str) -> Table:
    """Every step of a sweep (rows), rise / settling / e_ss per column, then the median and worst rows."""
    columns = list(sweeps)
    first = sweeps[columns[0]]
    rows = []
    for i, step in enumerate(first.steps):
        cells = [step.label, f"{fmt(step.start, unit, 1)} -> {fmt(step.target, unit, 1)}"]
        for column in columns:
            steps = sweeps[column].steps
            s = steps[i] if i < len(steps) else None
            if s is None or s.metrics is None:
                cells.append(s.error if s is not None else "n/a")
                continue
            m = s.metrics
            settling = m.settling_s if math.isfinite(m.settling_s) else math.inf
            rise = m.rise_s if math.isfinite(m.rise_s) else math.inf
            cells.append(f"{fmt(rise, 's', 2)} / {fmt(settling, 's', 2)} / {fmt(m.ess_pct, '%', 3)}")
        rows.append(tuple(cells))
    for what in ("median", "worst"):
        cells = [what, ""]
        for column in columns:
            figs = sweeps[column].figures
            parts = []
            for f, u, d in (("rise_s", "s", 2), ("settling_s", "s", 2), ("ess_pct", "%", 3)):
                fig = figs[f]
                value = fig.median if what == "median" else fig.worst
                parts.append(fmt(value, u, d) + (f" ({fig.worst_step})" if what == "worst" else ""))
            cells.append(" / ".join(parts))
        rows.append(tuple(cells))
    headers = (
        "Step",
        "From -> to",
        *(f"{COLUMN_TITLES.get(c, c)}: rise / settling / e_ss" for c in columns),
    )
    return Table(headers, tuple(rows), caption)


def ess_table(ess: Mapping[str, Mapping[str, Sequence[tuple[str, float]]]]) -> Table:
    """The steady-state error of every step (rows: experiment and step), one column per result column."""
    columns = list(ess)
    rows = []
    experiments = dict.fromkeys(e for c in columns for e in ess[c])
    for experiment in experiments:
        labels = dict.fromkeys(label for c in columns for label, _ in ess[c].get(experiment, ()))
        for label in labels:
            cells = [experiment, label]
            for column in columns:
                values = dict(ess[column].get(experiment, ()))
                cells.append(fmt(values.get(label), "%", 3))
            rows.append(tuple(cells))
    headers = ("Experiment", "Step", *(COLUMN_TITLES.get(c, c) for c in columns))
    return Table(headers, tuple(rows), "Steady-state error at every step and every multistep level")


def deflection_table(
    rows: Sequence[DeflectionRow], delays_s: Sequence[float], paper_law: Sequence[DeflectionRow] = ()
) -> Table:
    """Table 3: theory, the paper's two real-time columns, ours read from the samples (peak, at delays),
    the fitted static deflection as a labelled extra with its residual, and the paper law's peak."""
    paper = {p["ks_n_per_mm"]: p for p in paper_data.TABLE3_DEFLECTION}
    law = {r.ks_n_per_mm: r for r in paper_law}
    out = []
    for r in rows:
        p = paper.get(r.ks_n_per_mm, {})
        ni = p.get("ni_mm")
        error = 100.0 * (r.peak_mm - ni) / ni if ni else math.nan
        cells = [
            f"{r.ks_n_per_mm:g} N/mm",
            fmt(r.theory_mm, "mm", 2),
            fmt(ni, "mm", 2),
            fmt(p.get("embedded_mm"), "mm", 2),
            fmt(r.peak_mm, "mm", 2),
            fmt(error, "%", 1),
            fmt(r.peak_time_s, "s", 2),
            *(fmt(r.at_delay_mm.get(d), "mm", 2) for d in delays_s),
            f"{fmt(r.static_mm, 'mm', 2)} (residual {fmt(r.static_residual_mm, 'mm', 2)} RMS)",
        ]
        if law:
            cells.append(fmt(law[r.ks_n_per_mm].peak_mm if r.ks_n_per_mm in law else None, "mm", 2))
        out.append(tuple(cells))
    headers = [
        "Stiffness ks",
        "Theory m g / ks",
        "Paper: NI devices",
        "Paper: embedded",
        "Ours: peak deflection",
        "Ours peak vs paper NI",
        "Peak at",
        *(f"Ours: at {d:g} s" for d in delays_s),
        "Extra, fitted: static deflection (integrator decay fitted out)",
    ]
    if law:
        headers.append("Paper law: peak (not gated)")
    return Table(tuple(headers), tuple(out), "Table 3: deflection under the mass, read from the samples")


def statements_table(statements: Sequence[Statement]) -> Table:
    """The paper's qualitative observations, whether the samples bear them out, and the evidence."""
    rows = tuple(
        (s.text, "n/a" if s.holds is None else ("true" if s.holds else "FALSE"), s.evidence)
        for s in statements
    )
    return Table(("The paper says", "Here", "Evidence"), rows, "Figures 16-17: the paper's observations")


def checks_table(checks: Sequence[Check]) -> Table:
    """The scorecard: each gated figure with its value, target, verdict and what lies behind it."""
    rows = []
    for c in checks:
        if c.unit == "":
            value = "n/a" if math.isnan(c.value) else ("true" if c.value else "false")
        else:
            value = fmt(c.value, c.unit, 2)
        rows.append((c.name, value, c.target, "pass" if c.passed else "MISS", c.note))
    return Table(("Check", "Value", "Target", "Verdict", "Behind it"), tuple(rows), "Fidelity scorecard")
