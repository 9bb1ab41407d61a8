"""``summary.json``: every metric of a campaign's report in machine-readable form.

JSON has no infinity: a figure that never happened (a step that never rose or settled, +inf in the
report) is written as the string ``"never"``, so a reader tells it from a figure that could not be read at
all (null). The console summary (bench.report.console) prints from this file alone.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

from bench.report import analysis, paper_data, sweeps
from bench.report.scorecard import Check

NEVER = "never"
"""How summary.json writes +inf: the step never got there."""


def clean(value: Any) -> Any:
    """JSON-safe: +inf becomes "never", NaN and -inf null, tuples lists, float keys strings."""
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return NEVER if value == math.inf else None
    if isinstance(value, Mapping):
        return {(f"{k:g}" if isinstance(k, float) else str(k)): clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [clean(v) for v in value]
    return value


def _strokes(strokes: Sequence[Any]) -> list[dict[str, object]]:
    return [s.as_dict() for s in strokes]


def table_summary(table: Mapping[str, analysis.StepSummary]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for column, s in table.items():
        entry: dict[str, Any] = {**s.values, "repeats": s.repeats, "experiment": s.experiment}
        entry["stroke"] = _strokes(s.strokes)
        if s.invalid:
            entry["invalid"] = s.invalid
        if s.steps:
            entry["settling_band"] = s.steps[0].settling_band
            entry["steady_end_s"] = s.steps[0].steady_end_s
        if s.reference is not None:
            entry["python_control"] = dict(s.reference)
        elif s.reference_note:
            entry["python_control_note"] = s.reference_note
        out[column] = entry
    return out


def _figures(figures: Mapping[str, sweeps.SweepFigure]) -> dict[str, Any]:
    return {
        "median": {f: fig.median for f, fig in figures.items()},
        "worst": {f: {"value": fig.worst, "step": fig.worst_step} for f, fig in figures.items()},
        "step_count": len(next(iter(figures.values())).values) if figures else 0,
    }


def sweep_summary(table: Mapping[str, sweeps.SweepSummary], quantity: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for column, s in table.items():
        out[column] = {
            "experiment": s.experiment,
            "steps": [
                {
                    "label": step.label,
                    "start": step.start,
                    "target": step.target,
                    "direction": sweeps.direction_name(quantity, step.direction) if step.direction else "",
                    **({} if step.metrics is None else step.metrics.as_dict()),
                    **({"error": step.error} if step.error else {}),
                    **({"invalid": step.invalid} if step.invalid else {}),
                }
                for step in s.steps
            ],
            **_figures(s.figures),
            "by_direction": {
                sweeps.direction_name(quantity, d): _figures(figs) for d, figs in s.by_direction.items()
            },
        }
    return out


def table3_summary(rows: Sequence[analysis.DeflectionRow]) -> list[dict[str, Any]]:
    paper3 = {p["ks_n_per_mm"]: p for p in paper_data.TABLE3_DEFLECTION}
    return [
        {
            "ks_n_per_mm": r.ks_n_per_mm,
            "mass_kg": r.mass_kg,
            "theory_mm": r.theory_mm,
            "peak_mm": r.peak_mm,
            "peak_time_s": r.peak_time_s,
            "at_delay_mm": r.at_delay_mm,
            "fitted_static_mm": r.static_mm,
            "fitted_static_residual_mm": r.static_residual_mm,
            "repeats": r.repeats,
            "column": r.column,
            "paper_ni_mm": paper3.get(r.ks_n_per_mm, {}).get("ni_mm"),
            "paper_embedded_mm": paper3.get(r.ks_n_per_mm, {}).get("embedded_mm"),
            **({"invalid": r.invalid} if r.invalid else {}),
        }
        for r in rows
    ]


def checks_summary(checks: Sequence[Check]) -> list[dict[str, Any]]:
    return [
        {
            "key": c.key,
            "section": c.section,
            "name": c.name,
            "value": c.value,
            "unit": c.unit,
            "ours": c.ours,
            "paper": c.paper,
            "target": c.target,
            "passed": c.passed,
            "note": c.note,
        }
        for c in checks
    ]


def levels_summary(levels: Mapping[str, analysis.LevelsSummary]) -> dict[str, Any]:
    return {
        column: {
            "experiment": lv.experiment,
            "levels": [{"step": label, "ess_pct": v} for label, v in zip(lv.labels, lv.ess_pct, strict=True)],
            **({"invalid": lv.invalid} if lv.invalid else {}),
        }
        for column, lv in levels.items()
    }
