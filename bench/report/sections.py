"""The campaign report as a document: the scorecard first, then each part of the paper with its tables and,
beside them, its figures; the conventions, the databases that could not be read and every run at the end.

Pure: builds :mod:`bench.report.document` blocks from an analysis (bench.report.build) and the figures
already written; renders nothing, writes nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.report import paper_data
from bench.report.analysis import describe_run
from bench.report.document import Block, Bullets, Contents, Heading, Image, Paragraph, Table
from bench.report.kinds import KindCatalogue
from bench.report.limits import END_STOP_MARGIN_MM, STROKE_MM
from bench.report.metrics import RISE_LIMITS, SENSOR_STEP, SETTLING_BAND, STEADY_WINDOW_S
from bench.report.paper_data import TABLE3_GRAVITY_M_S2
from bench.report.runs import RunData, Unreadable
from bench.report.scorecard import by_key
from bench.report.style import FIGURE_NOTE
from bench.report.tables import (
    checks_table,
    deflection_table,
    levels_table,
    statements_table,
    step_table,
    stroke_cell,
    sweep_table,
)

if TYPE_CHECKING:
    from bench.report.build import Analysis, ReportInputs

Figures = Mapping[str, Sequence[tuple[Path, str]]]
"""Experiment -> its figures (path, caption)."""

CONVENTIONS: tuple[str, ...] = (
    "Each step is measured from the first sample whose recorded setpoint shows the new value, on the "
    "deviation from the value held before it; control.step_info gets that deviation with the reference "
    "step (not the measured final value) as its final value.",
    f"Rise time: {RISE_LIMITS[0] * 100:g} % to {RISE_LIMITS[1] * 100:g} % of the reference step. "
    f"Settling time: from the step until the response stays within {SETTLING_BAND * 100:g} % of the "
    "reference step around the reference, the band never narrower than one sensor step "
    f"(+-{SENSOR_STEP['position']:g} mm, one encoder count; +-{SENSOR_STEP['force']:g} N, one count of eq "
    "40's force ADC): a 30 N step's 2 % (+-0.60 N) is narrower than one count, and a loop that dithers "
    "between the two counts around its setpoint would never settle in it. Each table states the band it "
    "used. Overshoot: peak beyond the reference in percent of the step.",
    "Percent steady-state error: 100 |r - y_ss| / |r - y0|, y_ss the mean over the last "
    f"{STEADY_WINDOW_S:g} s of the step's segment (for a step from zero, 100 |r - y_ss| / |r|). The "
    "paper's step figures run 18 s and its multistep figures hold each level 3 s, so e_ss is read where "
    "the paper reads it: at the end of an 18 s record for the tables' steps and sweeps, at the end of "
    "each level's hold for a multistep (docs/paper.md, Tables and step amplitudes); each table states the "
    "time it used.",
    "A figure that never happened (a step that never rose to 90 % or never settled in its record) reads "
    "'never' and counts as infinitely slow; 'n/a' is a figure that could not be read at all.",
    f"End stops and soft limits: a run whose rod came within {END_STOP_MARGIN_MM:g} mm of an end stop "
    f"(0 or {STROKE_MM:g} mm) or left SOFT_MIN..SOFT_MAX (the registers it ran with) fails every figure "
    "read from it, with the reason, whatever the board latched; in a sweep it counts as never.",
    "RMS tracking error: sqrt(mean((r - y)^2)) over the step's segment, in the signal's unit.",
    "Simulation column: the built-in emulator with the linear plant of eq (6)/(7), held against the paper's "
    "simulation column (with the reason beside any figure the paper's stated parameters cannot give, "
    "docs/paper.md) and against python-control: an independent closed-loop simulation "
    "(control.input_output_response) of the same law, gains, PWM limit, rounding and sensor "
    "quantisation, from the registers the run started with (docs/paper.md: eq 35's companion form, the "
    "eq 20 observer or the offset-free independent model).",
    f"Table 3: theory is eq (27), delta = m g / ks with g = {TABLE3_GRAVITY_M_S2:g} m/s^2 (docs/paper.md). "
    "The deflection is read from the samples: its peak after the mass is hung on, and its value at fixed "
    "delays after that; the peak is compared with the paper's measured (NI) column. With the compliance "
    "integrator (eq 42) the deflection decays (time constant ks / kI); the static deflection delta_0 of "
    "delta_0 exp(-t kI / ks) fitted from 1 s after the event is shown as a labelled extra with its residual, "
    "never compared.",
    "Sweeps: Tables 1 and 2 are also measured over steps of several amplitudes in both directions, one run "
    "each, every run from the same state (the emulator's fixture resets plant and board before each run). "
    "Per direction, rise and settling pass on the median of its steps and its worst case (the step "
    "furthest from the paper's value, too fast or too slow) is held to a looser target beside it.",
    "Simulation column: the force is read through eq (40)'s ADC (0.8437 N per count), as on the board; the "
    "paper's Simulink column had no ADC, so the simulation's force e_ss is bounded by the count (0.84 N is "
    "0.94 % of a 90 N step; a loop that dithers between two counts averages less), not by the law. The "
    "linear models restart at rest when the board changes its control mode (docs/plant.md).",
    "Paper law column: the experiment column's plant and experiments with the paper's own PFC-O law "
    "(CONTROL_LAW paper) and no valve compensation; reported beside the experiment, never gated.",
    "Device time is the time base (tick x Ts, Ts = 0.01 s); lost samples are recorded as gaps, never "
    "interpolated.",
)


def report_blocks(
    inputs: ReportInputs,
    runs: Sequence[RunData],
    result: Analysis,
    data: Mapping[str, Any],
    made: Figures,
    out_dir: Path,
    *,
    unreadable: Sequence[Unreadable] = (),
    aside: Sequence[Path] = (),
) -> list[Block]:
    """Every block of report.md / report.html, in order."""
    placed: set[str] = set()

    def figures(experiment: str | None) -> list[Block]:
        if experiment is None or experiment in placed:
            return []
        placed.add(experiment)
        return [
            Image(_relative(p, out_dir), f"{caption} ({FIGURE_NOTE})")
            for p, caption in made.get(experiment, ())
        ]

    checks = by_key(result.checks)
    blocks: list[Block] = [*_header(inputs, runs, result, data, unreadable), Contents(levels=(2, 3))]
    blocks += [Heading(2, "Scorecard"), checks_table(result.checks)]
    for tag, label, quantity, step, sweep in (
        ("table1", "Table 1: position control", "position", inputs.table1, inputs.table1_sweep),
        ("table2", "Table 2: force control", "force", inputs.table2, inputs.table2_sweep),
    ):
        blocks += _table_section(tag, label, quantity, step, sweep, inputs, result, checks, figures)
    for quantity, title, key in (
        ("position", "Figure 13: position multistep", "figure13.ess_pct"),
        ("force", "Figures 12 and 15: force multistep", "figures12_15.ess_pct"),
    ):
        experiment = result.multisteps.get(quantity)
        blocks.append(Heading(2, title))
        if experiment is None or experiment not in result.levels:
            blocks.append(
                Paragraph("The campaign has no completed run of this figure: a miss on the scorecard.")
            )
            continue
        blocks.append(
            Paragraph(f"Experiment '{experiment}': {_params_text(inputs.params.get(experiment, {}))}.")
        )
        blocks.append(
            levels_table(f"{title}: e_ss at every level", result.levels[experiment], checks.get(key))
        )
        blocks += figures(experiment)
    blocks += _table3_section(inputs, result, runs, checks, figures)
    blocks += _compliance_section(inputs, result, figures)
    for experiment in inputs.experiments:
        if experiment in placed or (experiment not in made and experiment not in result.levels):
            continue
        blocks.append(Heading(2, f"Experiment '{experiment}' ({inputs.experiments[experiment]})"))
        blocks.append(
            Paragraph(_params_text(inputs.params.get(experiment, {})) + "; not compared with the paper.")
        )
        if experiment in result.levels:
            blocks.append(
                levels_table(f"'{experiment}': e_ss at every step", result.levels[experiment], None)
            )
        blocks += figures(experiment)
    calibrations = _calibrations(runs)
    if calibrations:
        blocks += [Heading(2, "Valve calibration"), Bullets(tuple(calibrations))]
    blocks += [Heading(2, "Conventions"), Bullets(CONVENTIONS)]
    if unreadable:
        blocks.append(Heading(2, "Databases that could not be read"))
        blocks.append(_unreadable_table(unreadable, out_dir))
    blocks.append(Heading(2, "Runs"))
    blocks.append(_runs_table(runs, data["runs"], out_dir, aside, unreadable, inputs.kinds))
    return blocks


def _header(
    inputs: ReportInputs,
    runs: Sequence[RunData],
    result: Analysis,
    data: Mapping[str, Any],
    unreadable: Sequence[Unreadable],
) -> list[Block]:
    totals = data["totals"]
    passed, total = data["scorecard"]["passed"], data["scorecard"]["total"]
    lines = [
        f"Campaign file: {inputs.campaign_file} (sha256 {inputs.campaign_sha256})",
        *(f"Column '{c}': {what}" for c, what in inputs.columns.items()),
        f"Runs: {totals['completed']} completed of {totals['runs']}; {totals['samples']} samples, "
        f"{totals['lost_samples']} lost (gaps)",
        f"Fidelity: {passed} of {total} figures of the paper campaign within target (the scorecard below; a "
        "figure not measured is a miss)",
    ]
    if unreadable:
        lines.append(
            f"Unreadable: {len(unreadable)} database(s), left out of every table: "
            + "; ".join(f"{u.path.name} ({u.reason})" for u in unreadable)
        )
    for r in runs:
        stroke = data["runs"].get(r.key, {}).get("stroke") or {}
        if stroke.get("reason"):
            lines.append(f"FAIL {r.key}: the rod {stroke['reason']}")
    return [
        Heading(1, f"Campaign {inputs.name}"),
        Paragraph(inputs.description or "(no description)"),
        Bullets(tuple(lines)),
    ]


def _reading(table: Mapping[str, Any], unit: str) -> str:
    """How a table's step was read: the settling band and the time of e_ss, from its metrics."""
    said: dict[str, list[str]] = {}
    for column, s in table.items():
        if not s.steps:
            continue
        m = s.steps[0]
        text = (
            f"settling band +-{m.settling_band:.3g} {unit}, e_ss the mean over "
            f"{m.steady_end_s - STEADY_WINDOW_S:.2f}-{m.steady_end_s:.2f} s after the step"
        )
        said.setdefault(text, []).append(column)
    if not said:
        return ""
    if len(said) == 1:
        return f"Read: {next(iter(said))}."
    return "Read: " + "; ".join(f"{', '.join(cols)}: {text}" for text, cols in said.items()) + "."


def _table_section(
    tag: str,
    label: str,
    quantity: str,
    step: str | None,
    sweep: str | None,
    inputs: ReportInputs,
    result: Analysis,
    checks: Mapping[str, Any],
    figures: Any,
) -> list[Block]:
    table = result.table1 if tag == "table1" else result.table2
    swept = result.sweep1 if tag == "table1" else result.sweep2
    paper = paper_data.TABLE1_POSITION if tag == "table1" else paper_data.TABLE2_FORCE
    unit = "mm" if quantity == "position" else "N"
    out: list[Block] = [Heading(2, label)]
    if step is None:
        out.append(Paragraph("The campaign names no experiment for this table: its figures are misses."))
    else:
        out.append(
            Paragraph(f"The table's step, experiment '{step}': {_params_text(inputs.params.get(step, {}))}.")
        )
        reading = _reading(table, unit)
        if reading:
            out.append(Paragraph(reading))
        out.append(step_table(f"{label}: the table's step", tag, table, paper, checks))
        for column, s in table.items():
            if s.invalid:
                out.append(Paragraph(f"FAIL, {column} column: {s.invalid}."))
        sim = table.get("simulation")
        if sim is not None and sim.reference is None and sim.reference_note:
            out.append(Paragraph(f"No python-control reference: {sim.reference_note}."))
        out += figures(step)
    out.append(Heading(3, f"{label.split(':')[0]} over the sweep, per direction"))
    if sweep is None or not swept:
        out.append(
            Paragraph("The campaign has no sweep for this table: its per-direction figures are misses.")
        )
        return out
    out.append(
        Paragraph(
            f"Sweep '{sweep}': {_params_text(inputs.params.get(sweep, {}))}. Per direction, rise and "
            "settling pass on the median and the worst case is held to the looser target (the verdict of "
            "each step is that looser target); e_ss passes on the median."
        )
    )
    out.append(
        sweep_table(f"{label}: the sweep of steps", tag, quantity, swept, unit, paper["experiment"], checks)
    )
    out += figures(sweep)
    return out


def _table3_section(
    inputs: ReportInputs, result: Analysis, runs: Sequence[RunData], checks: Mapping[str, Any], figures: Any
) -> list[Block]:
    out: list[Block] = [Heading(2, "Table 3 and Figure 18: compliance with mass")]
    if inputs.table3 is None or not result.table3:
        out.append(
            Paragraph(
                "The campaign has no completed compliance-with-mass runs: Table 3's figures are misses."
            )
        )
        return out
    out.append(
        Paragraph(
            f"Experiment '{inputs.table3}': {_params_text(inputs.params.get(inputs.table3, {}))}. "
            "Compared with Table 3: the peak deflection read from the samples, against the paper's "
            f"measured (NI) column (see Conventions). Mounting: {_mountings(runs, inputs.table3)}."
        )
    )
    out.append(deflection_table(result.table3, inputs.deflection_delays_s, checks, result.table3_paper_law))
    out += figures(inputs.table3)
    return out


def _compliance_section(inputs: ReportInputs, result: Analysis, figures: Any) -> list[Block]:
    out: list[Block] = [Heading(2, "Figures 16-17: compliance without mass")]
    out.append(
        Paragraph(
            "The paper gives no numbers for Figures 16 and 17; its observations that can be false are "
            "checked from the samples. Its remark that the force feedback 'gives positive force' is not: a "
            "rod moving towards a target ahead of it has a positive mean force whatever the plant "
            "(docs/paper.md)."
        )
    )
    out.append(statements_table(result.statements, result.checks))
    out += figures(inputs.compliance)
    return out


def _relative(path: Path, root: Path) -> str:
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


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


def _unreadable_table(unreadable: Sequence[Unreadable], out_dir: Path) -> Table:
    rows = tuple((_relative(u.path, out_dir), f"FAIL: {u.reason}") for u in unreadable)
    return Table(("Database", "Read"), rows, "Left out of every table and figure", verdict_columns=(1,))


def _runs_table(
    runs: Sequence[RunData],
    summaries: Mapping[str, Any],
    out_dir: Path,
    aside: Sequence[Path],
    unreadable: Sequence[Unreadable],
    kinds: KindCatalogue,
) -> Table:
    rows = []
    for r in runs:
        summary = summaries.get(r.key, {})
        stroke = stroke_cell(summary.get("stroke"))
        rows.append(
            (
                r.key,
                r.status,
                str(r.time_s.size),
                str(r.lost_samples),
                stroke,
                describe_run(r, summary, kinds),
                _relative(r.db_path, out_dir),
            )
        )
    bad = {u.path: u.reason for u in unreadable}
    for path in aside:
        status = f"FAIL: unreadable: {bad[path]}" if path in bad else "earlier attempt, kept"
        rows.append(("(set aside by resume)", status, "", "", "-", "", _relative(path, out_dir)))
    for u in unreadable:
        if u.path not in set(aside):
            rows.append(("(unreadable)", f"FAIL: {u.reason}", "", "", "-", "", _relative(u.path, out_dir)))
    return Table(
        ("Run", "Status", "Samples", "Lost", "End stops, soft limits", "Figures", "Database"),
        tuple(rows),
        "Every run",
        verdict_columns=(1, 4),
    )
