"""The paper's Tables 1-3 with the paper's columns beside ours, and the fidelity checks, as tables."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from bench.report import paper_data
from bench.report.analysis import Check, DeflectionRow, StepSummary
from bench.report.document import Table

STEP_ROWS: tuple[tuple[str, str, str], ...] = (
    ("Settling time (T_S)", "settling_s", "s"),
    ("Rise time (T_R)", "rise_s", "s"),
    ("Percent steady state error (%e_ss)", "ess_pct", "%"),
    ("Overshoot", "overshoot_pct", "%"),
)
"""Rows of Tables 1 and 2: the paper's three, then overshoot (the paper reports none)."""


def fmt(value: float | None, unit: str = "", digits: int = 3) -> str:
    """A number for a table cell; ``n/a`` for a missing or non-finite one."""
    if value is None or not math.isfinite(value):
        return "n/a"
    text = f"{value:.{digits}f}"
    return f"{text} {unit}".strip()


def step_table(
    caption: str, ours: Mapping[str, StepSummary], paper: Mapping[str, Mapping[str, float]]
) -> Table:
    """Table 1 or 2: paper and ours (simulation), python-control, paper and ours (experiment)."""
    sim = ours.get("simulation")
    exp = ours.get("experiment")
    rows = []
    for label, key, unit in STEP_ROWS:
        digits = 4 if unit == "s" else 3
        rows.append(
            (
                label,
                fmt(paper["simulation"].get(key), unit, digits) if key in paper["simulation"] else "-",
                fmt(sim.values[key] if sim else None, unit, digits),
                fmt(sim.reference[key] if sim and sim.reference else None, unit, digits),
                fmt(paper["experiment"].get(key), unit, digits) if key in paper["experiment"] else "-",
                fmt(exp.values[key] if exp else None, unit, digits),
            )
        )
    headers = (
        "Specification",
        "Paper: simulation",
        "Ours: simulation (linear plant)",
        "python-control reference",
        "Paper: experiment",
        "Ours: experiment",
    )
    return Table(headers, tuple(rows), caption)


def deflection_table(rows: Sequence[DeflectionRow], delays_s: Sequence[float]) -> Table:
    """Table 3: theory, the paper's two real-time columns, ours (the chosen reading), other readings."""
    paper = {p["ks_n_per_mm"]: p for p in paper_data.TABLE3_DEFLECTION}
    out = []
    for r in rows:
        p = paper.get(r.ks_n_per_mm, {})
        error = 100.0 * (r.deflection_mm - r.theory_mm) / r.theory_mm
        out.append(
            (
                f"{r.ks_n_per_mm:g} N/mm",
                fmt(r.theory_mm, "mm", 2),
                fmt(p.get("ni_mm"), "mm", 2),
                fmt(p.get("embedded_mm"), "mm", 2),
                fmt(r.deflection_mm, "mm", 2),
                fmt(error, "%", 1),
                fmt(r.peak_mm, "mm", 2),
                *(fmt(r.at_delay_mm.get(d), "mm", 2) for d in delays_s),
                fmt(r.static_mm, "mm", 2),
            )
        )
    headers = (
        "Stiffness ks",
        "Theory m g / ks",
        "Paper: NI devices",
        "Paper: embedded",
        f"Ours ({rows[0].metric if rows else 'peak'})",
        "Ours vs theory",
        "Ours: peak",
        *(f"Ours: at {d:g} s" for d in delays_s),
        "Ours: static (integrator decay fitted out)",
    )
    return Table(headers, tuple(out), "Table 3: deflection under the mass")


def checks_table(checks: Sequence[Check]) -> Table:
    """The issue's fidelity figures with their verdicts."""
    rows = tuple((c.name, fmt(c.value, "%", 2), c.target, "pass" if c.passed else "MISS") for c in checks)
    return Table(("Check", "Value", "Target", "Verdict"), rows, "Fidelity figures")
