"""The campaign's verdict as plain text lines for a terminal, from ``summary.json`` alone.

What the campaign prints when it ends: the paper's tables with ours beside them (the table's step, then the
sweep's median and worst case per direction), any run whose rod reached an end stop or left the soft
limits, Table 3 read from the samples, the statements of Figures 16-17, the databases that could not be
read, and the scorecard's count with every figure that misses, its value and why. The full report says the
rest. It says "never" where the report says never (summary.json writes +inf as "never").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from bench.report.summary import NEVER

_FIELDS = (("settling_s", "settling s"), ("rise_s", "rise s"), ("ess_pct", "ess %"))

NOTE_CHARS = 160
"""A missed figure's reason is cut to this many characters on the terminal (the report has it whole)."""


def _num(value: Any, digits: int = 3) -> str:
    if value == NEVER:
        return "never"
    if value is None or not isinstance(value, int | float) or math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "never"
    return f"{value:.{digits}f}"


def _table_lines(summary: Mapping[str, Any], key: str, title: str) -> list[str]:
    paper = summary["paper"][key]
    ours = summary.get(key, {})
    if not ours:
        return [f"{title}: the campaign has no run of the table's step (its figures are misses)"]
    headers = ["paper sim", "ours sim", "pyctrl", "paper exp", "ours exp"]
    law = ours.get("paper_law")
    if law is not None:
        headers.append("paper law")
    lines = [f"{title:<18} " + " ".join(f"{h:>11}" for h in headers)]
    sim = ours.get("simulation", {})
    exp = ours.get("experiment", {})
    for field, label in _FIELDS:
        cells = [
            paper["simulation"][field],
            sim.get(field),
            (sim.get("python_control") or {}).get(field),
            paper["experiment"][field],
            exp.get(field),
        ]
        if law is not None:
            cells.append(law.get(field))
        lines.append(f"  {label:<16} " + " ".join(f"{_num(c):>11}" for c in cells))
    for column, entry in ours.items():
        if entry.get("invalid"):
            lines.append(f"  FAIL {column} column, the table's step: {entry['invalid']}")
    return lines


def _sweep_lines(summary: Mapping[str, Any], key: str, title: str) -> list[str]:
    swept = (summary.get(f"{key}_sweep") or {}).get("experiment")
    if not swept:
        return [f"{title} sweep: the campaign has no sweep of this table in the experiment column"]
    ways = list(swept.get("by_direction", {}))
    headers = [f"{w} {stat}" for w in ways for stat in ("median", "worst")]
    lines = [f"{title + ' sweep':<18} " + " ".join(f"{h:>17}" for h in headers)]
    for field, label in _FIELDS:
        cells = []
        for way in ways:
            figures = swept["by_direction"][way]
            cells.append(_num(figures["median"].get(field)))
            worst = figures["worst"].get(field) or {}
            cells.append(f"{_num(worst.get('value'))} ({str(worst.get('step', '')).split('=')[-1]})")
        lines.append(f"  {label:<16} " + " ".join(f"{c:>17}" for c in cells))
    for step in swept.get("steps", []):
        if step.get("invalid"):
            lines.append(f"  FAIL {step['label']}: {step['invalid']}")
    return lines


def _table3_lines(summary: Mapping[str, Any]) -> list[str]:
    rows = summary.get("table3") or []
    if not rows:
        return []
    law = {r["ks_n_per_mm"]: r for r in summary.get("table3_paper_law") or []}
    head = ["theory", "paper NI", "ours peak", "at 0.5 s", "at 1 s", "at 2 s"]
    if law:
        head.append("paper law")
    lines = [f"{'Table 3 deflection':<18} " + " ".join(f"{h:>10}" for h in head)]
    for row in rows:
        at = row.get("at_delay_mm") or {}
        cells = [row["theory_mm"], row.get("paper_ni_mm"), row["peak_mm"], at.get("0.5"), at.get("1")]
        cells.append(at.get("2"))
        if law:
            cells.append(law.get(row["ks_n_per_mm"], {}).get("peak_mm"))
        lines.append(f"  ks {row['ks_n_per_mm']:<13g} " + " ".join(f"{_num(c, 2):>10}" for c in cells))
    return lines


def _value(check: Mapping[str, Any]) -> str:
    value = check.get("value")
    if check.get("unit") == "":
        return "n/a" if value is None else ("true" if value else "false")
    if check.get("unit") == "samples":
        return "n/a" if value is None else f"{value:g} samples"
    return f"{_num(value, 2)} %" if _num(value, 2) not in ("n/a", "never") else _num(value, 2)


def _scorecard_lines(summary: Mapping[str, Any]) -> list[str]:
    checks = summary.get("fidelity") or []
    if not checks:
        return []
    passed = sum(1 for c in checks if c["passed"])
    lines = [
        f"fidelity: {passed} of {len(checks)} figures of the paper campaign within target (see the report)"
    ]
    for c in checks:
        if c["passed"]:
            continue
        note = str(c.get("note") or "")
        if len(note) > NOTE_CHARS:
            note = note[: NOTE_CHARS - 3] + "..."
        lines.append(f"  MISS {c['name']}: {_value(c)} (target {c['target']}){f'; {note}' if note else ''}")
    return lines


def summary_lines(summary: Mapping[str, Any]) -> list[str]:
    """The paper's tables, ours beside theirs, the statements and the verdict, as plain text lines."""
    lines: list[str] = []
    for bad in summary.get("unreadable") or []:
        lines.append(f"UNREADABLE {bad['db']}: {bad['reason']} (left out of the report)")
    lines += _table_lines(summary, "table1", "Table 1 position")
    lines += _sweep_lines(summary, "table1", "Table 1")
    lines += _table_lines(summary, "table2", "Table 2 force")
    lines += _sweep_lines(summary, "table2", "Table 2")
    lines += _table3_lines(summary)
    for statement in summary.get("statements") or []:
        holds = statement["holds"]
        said = "n/a" if holds is None else ("true" if holds else "FALSE")
        lines.append(f"Figures 16-17: {statement['text']}: {said} ({statement['evidence']})")
    steps = {
        entry.get("experiment") for t in ("table1", "table2") for entry in (summary.get(t) or {}).values()
    }
    swept = {
        (summary.get(f"{t}_sweep") or {}).get("experiment", {}).get("experiment")
        for t in ("table1", "table2")
    }
    for key, run in (summary.get("runs") or {}).items():
        reason = (run.get("stroke") or {}).get("reason")
        told = run.get("experiment") in steps or (
            run.get("experiment") in swept and run.get("column") == "experiment"
        )
        if reason and not told:
            lines.append(f"FAIL {key}: the rod {reason}")
    lines += _scorecard_lines(summary)
    return lines
