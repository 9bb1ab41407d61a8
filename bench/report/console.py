"""The campaign's verdict as plain text lines for a terminal, from ``summary.json`` alone.

What the campaign prints when it ends: the paper's tables with ours beside them (the table's step and, where
the campaign has one, the sweep's median and worst case), Table 3 read from the samples, the statements of
Figures 16-17, and how many scorecard figures are within target. The full report says the rest.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

_FIELDS = (("settling_s", "settling s"), ("rise_s", "rise s"), ("ess_pct", "ess %"))


def _num(value: Any, digits: int = 3) -> str:
    if value is None:
        return "n/a"
    if not isinstance(value, int | float) or math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "never"
    return f"{value:.{digits}f}"


def _table_lines(summary: Mapping[str, Any], key: str, title: str) -> list[str]:
    paper = summary["paper"][key]
    ours = summary.get(key, {})
    sweep = summary.get(f"{key}_sweep", {})
    if not ours and not sweep:
        return []
    headers = ["paper sim", "ours sim", "pyctrl", "paper exp", "ours exp"]
    law = ours.get("paper_law")
    if law is not None:
        headers.append("paper law")
    swept = sweep.get("experiment")
    if swept:
        headers += ["sweep med", "sweep worst"]
    lines = [f"{title:<18} " + " ".join(f"{h:>11}" for h in headers)]
    sim = ours.get("simulation", {})
    exp = ours.get("experiment", {})
    for field, label in _FIELDS:
        cells = [
            paper["simulation"][field],
            sim.get(field),
            sim.get("python_control", {}).get(field),
            paper["experiment"][field],
            exp.get(field),
        ]
        if law is not None:
            cells.append(law.get(field))
        if swept:
            cells += [swept["median"].get(field), swept["worst"].get(field, {}).get("value")]
        lines.append(f"  {label:<16} " + " ".join(f"{_num(c):>11}" for c in cells))
    return lines


def summary_lines(summary: Mapping[str, Any]) -> list[str]:
    """The paper's tables, ours beside theirs, the statements and the verdict, as plain text lines."""
    lines: list[str] = []
    lines += _table_lines(summary, "table1", "Table 1 position")
    lines += _table_lines(summary, "table2", "Table 2 force")
    rows = summary.get("table3") or []
    if rows:
        law = {r["ks_n_per_mm"]: r for r in summary.get("table3_paper_law") or []}
        head = ["theory", "paper NI", "ours peak", "at 0.5 s", "at 1 s", "at 2 s"]
        if law:
            head.append("paper law")
        lines.append(f"{'Table 3 deflection':<18} " + " ".join(f"{h:>10}" for h in head))
        for row in rows:
            at = row.get("at_delay_mm") or {}
            cells = [row["theory_mm"], row.get("paper_ni_mm"), row["peak_mm"], at.get("0.5"), at.get("1")]
            cells.append(at.get("2"))
            if law:
                cells.append(law.get(row["ks_n_per_mm"], {}).get("peak_mm"))
            lines.append(f"  ks {row['ks_n_per_mm']:<13g} " + " ".join(f"{_num(c, 2):>10}" for c in cells))
    for statement in summary.get("statements") or []:
        holds = statement["holds"]
        verdict = "n/a" if holds is None else ("true" if holds else "FALSE")
        lines.append(f"Figures 16-17: {statement['text']}: {verdict} ({statement['evidence']})")
    checks = summary.get("fidelity") or []
    if checks:
        passed = sum(1 for c in checks if c["passed"])
        missed = [c["name"] for c in checks if not c["passed"]]
        lines.append(f"fidelity: {passed} of {len(checks)} figures within target (see the report)")
        if missed:
            lines.append("  missed: " + "; ".join(missed))
    return lines
