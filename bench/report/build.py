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
from bench.report import analysis, paper_data, scorecard, statements, sweeps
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
from bench.report.tables import (
    checks_table,
    deflection_table,
    ess_table,
    statements_table,
    step_table,
    sweep_table,
)
from protocol.constants import FirmwareTarget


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
    deflection_delays_s: tuple[float, ...]
    table1_sweep: str | None = None
    table2_sweep: str | None = None
    compliance: str | None = None
    """The experiment whose runs are Figures 16-17 (its observations are checked as statements)."""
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
    "The deflection is read from the samples: its peak after the mass is hung on, and its value at fixed "
    "delays after that; the peak is compared with the paper's measured (NI) column. With the compliance "
    "integrator (eq 42) the deflection decays (time constant ks / kI); the static deflection delta_0 of "
    "delta_0 exp(-t kI / ks) fitted from 1 s after the event is shown as a labelled extra with its residual, "
    "never compared.",
    "Sweeps: Tables 1 and 2 are also measured over steps of several amplitudes in both directions, one run "
    "each, every run from the same state (the emulator's fixture resets plant and board before each run). "
    "A figure passes on the sweep's median and its worst case (the step furthest from the paper's value) "
    "is held to a looser target beside it; a step that never rises or settles counts as never.",
    "Simulation column: the force is read through eq (40)'s ADC (0.8437 N per count), as on the board; the "
    "paper's Simulink column had no ADC, so the simulation's force e_ss is bounded by the count (0.84 N is "
    "0.94 % of a 90 N step; a loop that dithers between two counts averages less), not by the law. The "
    "linear models restart at rest when the board changes its control mode (docs/plant.md).",
    "Paper law column: the experiment column's plant and experiments with the paper's own PFC-O law "
    "(CONTROL_LAW paper) and no valve compensation; reported beside the experiment, never gated.",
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


def _sweep_summary(table: Mapping[str, sweeps.SweepSummary]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for column, s in table.items():
        out[column] = {
            "experiment": s.experiment,
            "steps": [
                {
                    "label": step.label,
                    "start": step.start,
                    "target": step.target,
                    **({} if step.metrics is None else step.metrics.as_dict()),
                    **({"error": step.error} if step.error else {}),
                }
                for step in s.steps
            ],
            "median": {f: fig.median for f, fig in s.figures.items()},
            "worst": {f: {"value": fig.worst, "step": fig.worst_step} for f, fig in s.figures.items()},
        }
    return out


def _table3_summary(rows: Sequence[analysis.DeflectionRow]) -> list[dict[str, Any]]:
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
        }
        for r in rows
    ]


@dataclass(frozen=True)
class Analysis:
    """Everything the report shows, computed once from the runs."""

    table1: Mapping[str, analysis.StepSummary]
    table2: Mapping[str, analysis.StepSummary]
    sweep1: Mapping[str, sweeps.SweepSummary]
    sweep2: Mapping[str, sweeps.SweepSummary]
    ess: Mapping[str, Mapping[str, Sequence[tuple[str, float]]]]
    """Column -> experiment -> (step, e_ss %)."""
    table3: Sequence[analysis.DeflectionRow]
    table3_paper_law: Sequence[analysis.DeflectionRow]
    statements: Sequence[statements.Statement]
    checks: Sequence[scorecard.Check]
    run_summaries: Mapping[str, Any]


def analyse(inputs: ReportInputs, runs: Sequence[RunData], context: ReportContext) -> Analysis:
    """The tables, sweeps, statements and scorecard of a campaign's runs."""
    table1 = analysis.summarize_steps(runs, inputs.table1)
    table2 = analysis.summarize_steps(runs, inputs.table2)
    sweep1 = sweeps.summarize_sweep(runs, inputs.table1_sweep, paper_data.TABLE1_POSITION["experiment"])
    sweep2 = sweeps.summarize_sweep(runs, inputs.table2_sweep, paper_data.TABLE2_FORCE["experiment"])
    summaries = {r.key: analysis.run_summary(r, context) for r in runs}
    columns = dict.fromkeys(r.column for r in runs)
    ess = {c: analysis.ess_by_experiment(runs, summaries, c) for c in columns}
    said = statements.compliance_statements(runs, inputs.compliance)
    checks = scorecard.scorecard(
        table1=table1,
        table2=table2,
        sweep1=sweep1,
        sweep2=sweep2,
        ess=ess.get(scorecard.GATED_COLUMN, {}),
        table3=context.table3,
        statements=said,
    )
    law3 = analysis.table3_rows(runs, inputs.table3, inputs.deflection_delays_s, column="paper_law")
    return Analysis(table1, table2, sweep1, sweep2, ess, context.table3, law3, said, checks, summaries)


def firmware_summary(runs: Sequence[RunData]) -> dict[str, list[dict[str, str]]]:
    """Which firmware build ran each column, as its boards reported it (FIRMWARE_TARGET and FIRMWARE_BUILD,
    recorded with every run's registers): one entry per distinct build, in run order."""
    out: dict[str, list[dict[str, str]]] = {}
    for run in runs:
        target = run.registers.get("FIRMWARE_TARGET")
        build = run.registers.get("FIRMWARE_BUILD")
        if target is None or build is None:
            entry = {"target": "not stated", "build": ""}
        else:
            try:
                name = FirmwareTarget(int(target)).name.lower()
            except ValueError:
                name = str(int(target))
            entry = {"target": name, "build": f"{int(build):08x}"}
        seen = out.setdefault(run.column, [])
        if entry not in seen:
            seen.append(entry)
    return out


def summary_json(inputs: ReportInputs, runs: Sequence[RunData], result: Analysis) -> dict[str, Any]:
    """Every metric in machine-readable form."""
    return _clean(
        {
            "campaign": {
                "name": inputs.name,
                "description": inputs.description,
                "file": inputs.campaign_file,
                "sha256": inputs.campaign_sha256,
                "columns": dict(inputs.columns),
            },
            "firmware": firmware_summary(runs),
            "conventions": list(CONVENTIONS),
            "table1": _table_summary(result.table1),
            "table1_sweep": _sweep_summary(result.sweep1),
            "table2": _table_summary(result.table2),
            "table2_sweep": _sweep_summary(result.sweep2),
            "ess_every_step": {
                column: {e: [{"step": s, "ess_pct": v} for s, v in steps] for e, steps in by_exp.items()}
                for column, by_exp in result.ess.items()
            },
            "table3": _table3_summary(result.table3),
            "table3_paper_law": _table3_summary(result.table3_paper_law),
            "statements": [
                {"text": s.text, "holds": s.holds, "evidence": s.evidence} for s in result.statements
            ],
            "fidelity": [
                {
                    "name": c.name,
                    "value": c.value,
                    "unit": c.unit,
                    "target": c.target,
                    "passed": c.passed,
                    "note": c.note,
                }
                for c in result.checks
            ],
            "runs": dict(result.run_summaries),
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
    table3 = analysis.table3_rows(runs, inputs.table3, inputs.deflection_delays_s)
    context = ReportContext(inputs.deflection_delays_s, table3, inputs.table3)
    result = analyse(inputs, runs, context)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    made = _figures(inputs, runs, context, fig_dir)
    summary = summary_json(inputs, runs, result)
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
                _verdict_line(result.checks),
            )
        ),
        Heading(2, "Conventions"),
        Bullets(CONVENTIONS),
    ]
    calibrations = _calibrations(runs)
    if calibrations:
        blocks.append(Heading(2, "Valve calibration"))
        blocks.append(Bullets(calibrations))
    for label, exp_name, table, sweep_name, sweep, paper, unit in (
        ("Table 1: position control", inputs.table1, result.table1, inputs.table1_sweep, result.sweep1,
         paper_data.TABLE1_POSITION, "mm"),
        ("Table 2: force control", inputs.table2, result.table2, inputs.table2_sweep, result.sweep2,
         paper_data.TABLE2_FORCE, "N"),
    ):  # fmt: skip
        blocks.append(Heading(2, label))
        if exp_name is None:
            blocks.append(Paragraph("The campaign has no experiment for this table."))
        else:
            blocks.append(
                Paragraph(f"Experiment '{exp_name}': {_params_text(inputs.params.get(exp_name, {}))}.")
            )
            blocks.append(step_table(label, table, paper))
            sim = table.get("simulation")
            if sim is not None and sim.reference is None and sim.reference_note:
                blocks.append(Paragraph(f"No python-control reference: {sim.reference_note}."))
        if sweep_name is not None and sweep:
            blocks.append(
                Paragraph(
                    f"Sweep '{sweep_name}': {_params_text(inputs.params.get(sweep_name, {}))}. Gated on the "
                    "experiment column's median (worst case beside it, see the scorecard)."
                )
            )
            blocks.append(sweep_table(f"{label}: the sweep of steps", sweep, unit))
    if any(result.ess.values()):
        blocks.append(Heading(2, "Steady-state error at every step"))
        blocks.append(ess_table(result.ess))
    blocks.append(Heading(2, "Table 3: compliance with mass"))
    if inputs.table3 is None or not table3:
        blocks.append(Paragraph("The campaign has no completed compliance-with-mass runs."))
    else:
        blocks.append(
            Paragraph(
                f"Experiment '{inputs.table3}': {_params_text(inputs.params.get(inputs.table3, {}))}. "
                "Compared with Table 3: the peak deflection read from the samples, against the paper's "
                f"measured (NI) column (see Conventions). Mounting: {_mountings(runs, inputs.table3)}."
            )
        )
        blocks.append(deflection_table(table3, inputs.deflection_delays_s, result.table3_paper_law))
    if result.statements:
        blocks.append(Heading(2, "Figures 16-17: compliance without mass"))
        blocks.append(statements_table(result.statements))
    blocks.append(Heading(2, "Fidelity"))
    blocks.append(checks_table(result.checks) if result.checks else Paragraph("No figures to check."))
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


def _calibrations(runs: Sequence[RunData]) -> list[str]:
    """One line per column whose runs wrote a measured valve calibration."""
    seen: dict[str, Mapping[str, Any]] = {}
    for r in runs:
        if r.calibration and r.column not in seen:
            seen[r.column] = r.calibration
    lines = []
    for column, cal in seen.items():
        regs = cal.get("registers", {})
        zones = cal.get("deadzone_pwm", {})
        lines.append(
            f"Column '{column}': measured on its board before its first run (docs/calibration.md; "
            f"{cal.get('file', '')}): dead zone {zones.get('extend')} PWM extending, {zones.get('retract')} "
            f"retracting, PWM_DEADZONE {regs.get('PWM_DEADZONE')}; knee POSITION_KNEE_COMMAND "
            f"{regs.get('POSITION_KNEE_COMMAND')} -> POSITION_KNEE_PWM {regs.get('POSITION_KNEE_PWM')} "
            f"(eq 6 speed {cal.get('knee_speed_mm_s')} mm/s)"
        )
    return lines


def _mountings(runs: Sequence[RunData], experiment: str) -> str:
    """How the cylinder of ``experiment``'s runs was mounted, per column."""
    seen = {
        r.column: (r.mounting.replace("_", " ") or "not reported (the operator mounts the rod)")
        for r in runs
        if r.experiment == experiment
    }
    return "; ".join(f"{column}: {how}" for column, how in seen.items()) or "no runs"


def verdict_counts(checks: Sequence[scorecard.Check]) -> tuple[int, int]:
    """(passed, total) of the scorecard."""
    return sum(1 for c in checks if c.passed), len(checks)


def _verdict_line(checks: Sequence[scorecard.Check]) -> str:
    passed, total = verdict_counts(checks)
    return f"Fidelity: {passed} of {total} figures within target (the scorecard at the end)"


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
