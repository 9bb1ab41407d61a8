"""Assemble a campaign's report: report.md, report.html, summary.json and the PNG figures.

The inputs are the run databases (the record) and what the campaign says fills each table; everything
else is computed here from the samples, so a report can be rebuilt at any time from the databases alone.
A database that cannot be read (corrupt, empty, not a run database) is named in the report and its run
counted as missing; the report is built from the others.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from bench.report import analysis, paper_data, render, scorecard, statements, summary, sweeps
from bench.report.document import render_html, render_markdown
from bench.report.kinds import KindCatalogue, ReportContext
from bench.report.runs import RunData, Unreadable, earlier_attempts, read_runs
from bench.report.sections import CONVENTIONS, report_blocks
from protocol.constants import FirmwareTarget

MULTISTEP_KINDS: dict[str, str] = {"position": "position_multistep", "force": "force_multistep"}
"""The kinds of the paper's multistep figures (13; 12 and 15), whose levels the scorecard reads."""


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
    kinds: KindCatalogue
    """The experiment kinds (the campaign passes ``bench.experiments.kinds.KINDS``)."""
    table1_sweep: str | None = None
    table2_sweep: str | None = None
    compliance: str | None = None
    """The experiment whose runs are Figures 16-17 (its observations are checked as statements)."""
    experiments: Mapping[str, str] = field(default_factory=dict)
    """Experiment name -> kind, in file order."""
    params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    """Experiment name -> its parameters as the file states them."""
    firmware: str = "python"
    """What the built-in emulators ran (``campaign run --firmware``)."""
    plant_impl: str = "python"
    """What integrated the built-in emulators' physical plants (``campaign run --plant-impl``)."""

    def first_of_kind(self, kind: str) -> str | None:
        """The first experiment of ``kind`` in the campaign file (None if it has none)."""
        return next((name for name, k in self.experiments.items() if k == kind), None)


@dataclass(frozen=True)
class ReportFiles:
    markdown: Path
    html: Path
    summary: Path
    figures: tuple[Path, ...]
    unreadable: tuple[Unreadable, ...] = ()
    """The databases the report could not read (named in it)."""


@dataclass(frozen=True)
class Analysis:
    """Everything the report shows, computed once from the runs."""

    table1: Mapping[str, analysis.StepSummary]
    table2: Mapping[str, analysis.StepSummary]
    sweep1: Mapping[str, sweeps.SweepSummary]
    sweep2: Mapping[str, sweeps.SweepSummary]
    levels: Mapping[str, Mapping[str, analysis.LevelsSummary]]
    """Experiment -> column -> the e_ss of its levels, for every stepping experiment outside the tables."""
    multisteps: Mapping[str, str | None]
    """"position" / "force" -> the experiment the scorecard reads as Figure 13 / Figures 12 and 15."""
    table3: Sequence[analysis.DeflectionRow]
    table3_paper_law: Sequence[analysis.DeflectionRow]
    statements: Sequence[statements.Statement]
    checks: Sequence[scorecard.Check]
    run_summaries: Mapping[str, Any]


def _levels(
    inputs: ReportInputs, runs: Sequence[RunData], summaries: Mapping[str, Any]
) -> dict[str, dict[str, analysis.LevelsSummary]]:
    tables = {inputs.table1, inputs.table2, inputs.table1_sweep, inputs.table2_sweep}
    out: dict[str, dict[str, analysis.LevelsSummary]] = {}
    for experiment in dict.fromkeys(r.experiment for r in runs):
        if experiment in tables:
            continue
        by_column = {}
        for column in dict.fromkeys(r.column for r in runs if r.experiment == experiment):
            levels = analysis.summarize_levels(runs, summaries, experiment, column)
            if levels is not None and (levels.labels or levels.invalid):
                by_column[column] = levels
        if by_column:
            out[experiment] = by_column
    return out


def _run_summary(run: RunData, context: ReportContext) -> dict[str, Any]:
    """A run's figures (analysis.run_summary, which the sweeps reduce too) and, for the report, where its
    rod went (bench.report.limits)."""
    out = analysis.run_summary(run, context)
    if run.time_s.size:
        out["stroke"] = analysis.run_stroke(run).as_dict()
    return out


def analyse(inputs: ReportInputs, runs: Sequence[RunData], context: ReportContext) -> Analysis:
    """The tables, sweeps, levels, statements and scorecard of a campaign's runs."""
    kinds = inputs.kinds
    table1 = analysis.summarize_steps(runs, inputs.table1, kinds)
    table2 = analysis.summarize_steps(runs, inputs.table2, kinds)
    paper1, paper2 = paper_data.TABLE1_POSITION["experiment"], paper_data.TABLE2_FORCE["experiment"]
    sweep1 = sweeps.summarize_sweep(runs, inputs.table1_sweep, paper1, kinds)
    sweep2 = sweeps.summarize_sweep(runs, inputs.table2_sweep, paper2, kinds)
    summaries = {r.key: _run_summary(r, context) for r in runs}
    multisteps = {q: inputs.first_of_kind(kind) for q, kind in MULTISTEP_KINDS.items()}
    said = statements.compliance_statements(runs, inputs.compliance)
    gated = scorecard.GATED_COLUMN
    checks = scorecard.scorecard(
        table1=table1,
        table2=table2,
        sweep1=sweep1,
        sweep2=sweep2,
        experiments={
            "table1": inputs.table1,
            "table1_sweep": inputs.table1_sweep,
            "table2": inputs.table2,
            "table2_sweep": inputs.table2_sweep,
            "table3": inputs.table3,
        },
        position_levels=analysis.summarize_levels(runs, summaries, multisteps["position"], gated),
        force_levels=analysis.summarize_levels(runs, summaries, multisteps["force"], gated),
        table3=context.table3,
        statements=said,
    )
    law3 = analysis.table3_rows(runs, inputs.table3, inputs.deflection_delays_s, column="paper_law")
    levels = _levels(inputs, runs, summaries)
    return Analysis(
        table1, table2, sweep1, sweep2, levels, multisteps, context.table3, law3, said, checks, summaries
    )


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


def summary_json(
    inputs: ReportInputs, runs: Sequence[RunData], result: Analysis, unreadable: Sequence[Unreadable] = ()
) -> dict[str, Any]:
    """Every metric in machine-readable form (bench.report.summary)."""
    passed, total = verdict_counts(result.checks)
    return summary.clean(
        {
            "campaign": {
                "name": inputs.name,
                "description": inputs.description,
                "file": inputs.campaign_file,
                "sha256": inputs.campaign_sha256,
                "columns": dict(inputs.columns),
                "firmware": inputs.firmware,
                "plant_impl": inputs.plant_impl,
            },
            "firmware": firmware_summary(runs),
            "conventions": list(CONVENTIONS),
            "table1": summary.table_summary(result.table1),
            "table1_sweep": summary.sweep_summary(result.sweep1, "position"),
            "table2": summary.table_summary(result.table2),
            "table2_sweep": summary.sweep_summary(result.sweep2, "force"),
            "levels": {e: summary.levels_summary(by) for e, by in result.levels.items()},
            "table3": summary.table3_summary(result.table3),
            "table3_paper_law": summary.table3_summary(result.table3_paper_law),
            "statements": [
                {"text": s.text, "holds": s.holds, "evidence": s.evidence, "invalid": s.invalid}
                for s in result.statements
            ],
            "scorecard": {"passed": passed, "total": total},
            "fidelity": summary.checks_summary(result.checks),
            "runs": dict(result.run_summaries),
            "unreadable": [{"db": str(u.path), "reason": u.reason} for u in unreadable],
            "totals": {
                "runs": len(inputs.db_paths),
                "read": len(runs),
                "completed": sum(r.completed for r in runs),
                "samples": int(sum(r.time_s.size for r in runs)),
                "lost_samples": int(sum(r.lost_samples for r in runs)),
            },
            "paper": paper_data.paper_summary(),
        }
    )


def _figures(
    inputs: ReportInputs, runs: Sequence[RunData], context: ReportContext, out: Path
) -> dict[str, list[tuple[Path, str]]]:
    """Each kind's figures, for the first experiment of each kind in the campaign file, by experiment;
    the kinds drawn side by side on the cores there are (:mod:`bench.report.render`)."""
    first_of_kind: dict[str, str] = {}
    for name, kind in inputs.experiments.items():
        first_of_kind.setdefault(kind, name)
    chosen = [(inputs.kinds[k], e) for k, e in first_of_kind.items() if k in inputs.kinds]
    tasks = [partial(kind.report.figures, runs, experiment, out, context) for kind, experiment in chosen]
    made = render.draw_all(tasks)
    return {experiment: figures for (_, experiment), figures in zip(chosen, made, strict=True)}


def build_report(inputs: ReportInputs, out_dir: Path) -> ReportFiles:
    """Analyse every run, then write the figures, ``summary.json``, ``report.md`` and ``report.html``."""
    present = [p for p in inputs.db_paths if p.exists()]
    aside = [a for p in inputs.db_paths for a in earlier_attempts(p)]
    runs, unreadable = read_runs(present)
    _, unreadable_aside = read_runs(aside)
    table3 = analysis.table3_rows(runs, inputs.table3, inputs.deflection_delays_s)
    context = ReportContext(
        inputs.deflection_delays_s, table3, inputs.table3, _paper_steps(inputs), kinds=inputs.kinds
    )
    result = analyse(inputs, runs, context)
    fig_dir = out_dir / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    made = _figures(inputs, runs, context, fig_dir)
    bad = [*unreadable, *unreadable_aside]
    data = summary_json(inputs, runs, result, bad)
    data["earlier_attempts"] = [str(a) for a in aside]
    summary_path = out_dir / "summary.json"
    summary_path.write_text(json.dumps(data, indent=2, sort_keys=False, allow_nan=False) + "\n")
    blocks = report_blocks(inputs, runs, result, data, made, out_dir, unreadable=bad, aside=aside)
    md_path = out_dir / "report.md"
    html_path = out_dir / "report.html"
    md_path.write_text(render_markdown(blocks))
    html_path.write_text(render_html(blocks, f"Campaign {inputs.name}"))
    figures = tuple(p for figs in made.values() for p, _ in figs)
    return ReportFiles(md_path, html_path, summary_path, figures, tuple(bad))


def _paper_steps(inputs: ReportInputs) -> dict[str, Mapping[str, Mapping[str, float]]]:
    """The experiments whose figures mark the paper's step figures (Table 1 and 2), with those figures."""
    out: dict[str, Mapping[str, Mapping[str, float]]] = {}
    for name, table in (
        (inputs.table1, paper_data.TABLE1_POSITION),
        (inputs.table1_sweep, paper_data.TABLE1_POSITION),
        (inputs.table2, paper_data.TABLE2_FORCE),
        (inputs.table2_sweep, paper_data.TABLE2_FORCE),
    ):
        if name is not None:
            out[name] = table
    return out


def verdict_counts(checks: Sequence[scorecard.Check]) -> tuple[int, int]:
    """(passed, total) of the scorecard."""
    return sum(1 for c in checks if c.passed), len(checks)
