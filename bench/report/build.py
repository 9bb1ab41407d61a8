"""Assemble a campaign's report: report.md, report.html, summary.json and the PNG figures.

The inputs are the run databases (the record) and what the campaign says fills each table; everything
else is computed here from the samples, so a report can be rebuilt at any time from the databases alone.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bench.experiments.catalog import KINDS
from bench.report import analysis, paper_data
from bench.report.document import (
    Block,
    Bullets,
    Heading,
    Image,
    Paragraph,
    Table,
    render_html,
    render_markdown,
)
from bench.report.kinds import ReportContext
from bench.report.metrics import RISE_LIMITS, SETTLING_BAND, STEADY_WINDOW_S
from bench.report.paper_data import TABLE3_GRAVITY_M_S2
from bench.report.runs import RunData, load_runs
from bench.report.tables import checks_table, deflection_table, step_table


@dataclass(frozen=True)
class ReportInputs:
    """What the report needs besides the databases: names, sources and the table choices."""

    name: str
    description: str
    campaign_file: str
    campaign_sha256: str
    columns: Mapping[str, str]
    """Column -> what ran it (``emulator, linear plant`` / ``hardware at /dev/ttyUSB0``)."""
    db_paths: Sequence[Path]
    """Every run database, in execution order."""
    table1: str | None
    table2: str | None
    table3: str | None
    table3_metric: str
    deflection_delays_s: tuple[float, ...]
    experiments: Mapping[str, str] = field(default_factory=dict)
    """Experiment name -> kind, in file order."""
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Experiment name -> its parameters as the file states them."""


@dataclass(frozen=True)
class ReportFiles:
    markdown: Path
    html: Path
    summary: Path
    figures: tuple[Path, ...]


CONVENTIONS: tuple[str, ...] = (
    "Each step is measured from the first sample whose recorded setpoint shows the new value, on the "
    "deviation from the value held before it; control.step_info gets that deviation with the reference "
    "step (not the measured final value) as its final value.",
    f"Rise time: {RISE_LIMITS[0] * 100:g} % to {RISE_LIMITS[1] * 100:g} % of the reference step. "
    f"Settling time: from the step until the response stays within {SETTLING_BAND * 100:g} % of the "
    "reference step around the reference. Overshoot: peak beyond the reference in percent of the step.",
    "Percent steady-state error: 100 |r - y_ss| / |r - y0|, y_ss the mean over the last "
    f"{STEADY_WINDOW_S:g} s of the step's segment (for a step from zero, 100 |r - y_ss| / |r|).",
    "RMS tracking error: sqrt(mean((r - y)^2)) over the step's segment, in the signal's unit.",
    "Simulation column: the built-in emulator with the linear plant of eq (6)/(7); python-control "
    "reference: an independent closed-loop simulation (control.input_output_response) of the same law, "
    "gains, PWM limit, rounding and sensor quantisation, from the registers the run started with "
    "(docs/paper.md: eq 35's companion form, the eq 20 observer or the offset-free independent model).",
    f"Table 3: theory is eq (27), delta = m g / ks with g = {TABLE3_GRAVITY_M_S2:g} m/s^2 (docs/paper.md). "
    "With the "
    "compliance integrator (eq 42) the deflection decays after the mass is applied (time constant ks / kI), "
    "so the peak deflection after the mass event and the deflection at fixed delays are both reported, and "
    "the static deflection delta_0 of delta(t) = delta_0 exp(-t kI / ks) fitted after the transient; the "
    "column compared with Table 3 is named in its header.",
    "Device time is the time base (tick x Ts, Ts = 0.01 s); lost samples are recorded as gaps, never "
    "interpolated.",
)


def _clean(value: Any) -> Any:
    """JSON-safe: NaN and infinities become null, tuples lists, float keys strings."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {(f"{k:g}" if isinstance(k, float) else str(k)): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    return value


def _table_summary(table: Mapping[str, analysis.StepSummary]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for column, s in table.items():
        entry: dict[str, Any] = {**s.values, "repeats": s.repeats, "experiment": s.experiment}
        if s.reference is not None:
            entry["python_control"] = dict(s.reference)
        elif s.reference_note:
            entry["python_control_note"] = s.reference_note
        out[column] = entry
    return out


def summary_json(
    inputs: ReportInputs,
    runs: Sequence[RunData],
    table1: Mapping[str, analysis.StepSummary],
    table2: Mapping[str, analysis.StepSummary],
    table3: Sequence[analysis.DeflectionRow],
    checks: Sequence[analysis.Check],
    context: ReportContext,
) -> dict[str, Any]:
    """Every metric in machine-readable form (the layout the issue names, plus details)."""
    paper3 = {p["ks_n_per_mm"]: p for p in paper_data.TABLE3_DEFLECTION}
    return _clean(
        {
            "campaign": {
                "name": inputs.name,
                "description": inputs.description,
                "file": inputs.campaign_file,
                "sha256": inputs.campaign_sha256,
                "columns": dict(inputs.columns),
            },
            "conventions": list(CONVENTIONS),
            "table1": _table_summary(table1),
            "table2": _table_summary(table2),
            "table3": [
                {
                    "ks_n_per_mm": r.ks_n_per_mm,
                    "mass_kg": r.mass_kg,
                    "theory_mm": r.theory_mm,
                    "deflection_mm": r.deflection_mm,
                    "metric": r.metric,
                    "peak_mm": r.peak_mm,
                    "at_delay_mm": r.at_delay_mm,
                    "static_mm": r.static_mm,
                    "repeats": r.repeats,
                    "paper_ni_mm": paper3.get(r.ks_n_per_mm, {}).get("ni_mm"),
                    "paper_embedded_mm": paper3.get(r.ks_n_per_mm, {}).get("embedded_mm"),
                }
                for r in table3
            ],
            "fidelity": [
                {"name": c.name, "value": c.value, "target": c.target, "passed": c.passed} for c in checks
            ],
            "runs": {r.key: analysis.run_summary(r, context) for r in runs},
            "totals": {
                "runs": len(runs),
                "completed": sum(r.completed for r in runs),
                "samples": int(sum(r.time_s.size for r in runs)),
                "lost_samples": int(sum(r.lost_samples for r in runs)),
            },
            "paper": paper_data.paper_summary(),
        }
    )


def _figures(inputs: ReportInputs, runs: Sequence[RunData], context: ReportContext, out: Path):
    """Each kind's figures, for the first experiment of each kind in the campaign file."""
    made: list[tuple[Path, str]] = []
    first_of_kind: dict[str, str] = {}
    for name, kind in inputs.experiments.items():
        first_of_kind.setdefault(kind, name)
    for kind_name, experiment in first_of_kind.items():
        kind = KINDS.get(kind_name)
        if kind is not None:
            made.extend(kind.report.figures(runs, experiment, out, context))
    return made


def build_report(inputs: ReportInputs, out_dir: Path) -> ReportFiles:
    """Analyse every run, then write the figures, ``summary.json``, ``report.md`` and ``report.html``."""
    runs = load_runs(p for p in inputs.db_paths if p.exists())
    table1 = analysis.summarize_steps(runs, inputs.table1)
    table2 = analysis.summarize_steps(runs, inputs.table2)
    table3 = analysis.table3_rows(runs, inputs.table3, inputs.table3_metric, inputs.deflection_delays_s)
    checks = analysis.fidelity_checks(table1, table2, table3)
    context = ReportContext(inputs.deflection_delays_s, table3, inputs.table3)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    made = _figures(inputs, runs, context, fig_dir)
    summary = summary_json(inputs, runs, table1, table2, table3, checks, context)
    summary_path = out_dir / "summary.json"
    summary_path.write_text(json.dumps(summary, indent=2, sort_keys=False, allow_nan=False) + "\n")

    blocks: list[Block] = [
        Heading(1, f"Campaign {inputs.name}"),
        Paragraph(inputs.description or "(no description)"),
        Bullets(
            (
                f"Campaign file: {inputs.campaign_file} (sha256 {inputs.campaign_sha256})",
                *(f"Column '{c}': {what}" for c, what in inputs.columns.items()),
                f"Runs: {summary['totals']['completed']} completed of {summary['totals']['runs']}; "
                f"{summary['totals']['samples']} samples, {summary['totals']['lost_samples']} lost (gaps)",
            )
        ),
        Heading(2, "Conventions"),
        Bullets(CONVENTIONS),
    ]
    for label, exp_name, table, paper in (
        ("Table 1: position control", inputs.table1, table1, paper_data.TABLE1_POSITION),
        ("Table 2: force control", inputs.table2, table2, paper_data.TABLE2_FORCE),
    ):
        blocks.append(Heading(2, label))
        if exp_name is None:
            blocks.append(Paragraph("The campaign has no experiment for this table."))
            continue
        blocks.append(Paragraph(f"Experiment '{exp_name}': {_params_text(inputs.params.get(exp_name, {}))}."))
        blocks.append(step_table(label, table, paper))
        sim = table.get("simulation")
        if sim is not None and sim.reference is None and sim.reference_note:
            blocks.append(Paragraph(f"No python-control reference: {sim.reference_note}."))
    blocks.append(Heading(2, "Table 3: compliance with mass"))
    if inputs.table3 is None or not table3:
        blocks.append(Paragraph("The campaign has no completed compliance-with-mass runs."))
    else:
        blocks.append(
            Paragraph(
                f"Experiment '{inputs.table3}': {_params_text(inputs.params.get(inputs.table3, {}))}. "
                f"Compared with Table 3: the {_metric_text(inputs.table3_metric)} (see Conventions)."
            )
        )
        blocks.append(deflection_table(table3, inputs.deflection_delays_s))
    blocks.append(Heading(2, "Fidelity"))
    blocks.append(checks_table(checks) if checks else Paragraph("No figures to check."))
    blocks.append(Heading(2, "Figures"))
    for path, caption in made:
        blocks.append(Image(str(path.relative_to(out_dir)), caption))
    blocks.append(Heading(2, "Runs"))
    blocks.append(_runs_table(runs, summary["runs"], out_dir))

    md_path = out_dir / "report.md"
    html_path = out_dir / "report.html"
    md_path.write_text(render_markdown(blocks))
    html_path.write_text(render_html(blocks, f"Campaign {inputs.name}"))
    return ReportFiles(md_path, html_path, summary_path, tuple(p for p, _ in made))


def _params_text(params: Mapping[str, Any]) -> str:
    if not params:
        return "parameters as in the campaign file"
    return ", ".join(f"{k} = {v}" for k, v in params.items())


def _metric_text(metric: str) -> str:
    if metric == "peak":
        return "peak deflection after the mass is applied"
    if metric == "static":
        return (
            "static deflection: the amplitude delta_0 of the integrator's known decay "
            "delta_0 exp(-t kI / ks) fitted to the deflection from 1 s after the mass is applied"
        )
    return f"deflection {metric.removeprefix('at_').removesuffix('s')} s after the mass is applied"


def _runs_table(runs: Sequence[RunData], summaries: Mapping[str, Any], out_dir: Path) -> Table:
    rows = []
    for r in runs:
        main = analysis.describe_run(r, summaries.get(r.key, {}))
        try:
            db = str(r.db_path.relative_to(out_dir))
        except ValueError:
            db = str(r.db_path)
        rows.append((r.key, r.status, str(r.time_s.size), str(r.lost_samples), main, db))
    return Table(("Run", "Status", "Samples", "Lost", "Figures", "Database"), tuple(rows), "Every run")
