"""The paper's Tables 1-3 with the paper's columns beside ours, the sweeps per direction, the multistep
levels, the statements of Figures 16-17 and the scorecard, as tables; each with the verdicts of the
scorecard's checks that read it, so no table shows a figure without saying whether it holds."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from bench.report import paper_data
from bench.report.analysis import DeflectionRow, LevelsSummary, StepSummary
from bench.report.document import Table
from bench.report.limits import StrokeReading
from bench.report.scorecard import SWEEP_WORST_REL, Check, verdict
from bench.report.statements import Statement
from bench.report.sweeps import DIRECTIONS, SweepStep, SweepSummary, direction_name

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


def fmt(value: float | str | None, unit: str = "", digits: int = 3) -> str:
    """A number for a table cell; ``n/a`` for a missing or NaN one, ``never`` for +inf (did not happen)."""
    if isinstance(value, str):
        return value
    if value is None or math.isnan(value):
        return "n/a"
    if math.isinf(value):
        return "never"
    text = f"{value:.{digits}f}"
    return f"{text} {unit}".strip()


def _strokes(summary: StepSummary | None) -> str:
    if summary is None or not summary.strokes:
        return "n/a"
    bad = [s for s in summary.strokes if not s.ok]
    return (bad or summary.strokes)[0].short()


def step_table(
    caption: str,
    tag: str,
    ours: Mapping[str, StepSummary],
    paper: Mapping[str, Mapping[str, float]],
    checks: Mapping[str, Check],
) -> Table:
    """Table 1 or 2 (the table's step): the paper's simulation and ours with the verdicts against the paper
    and python-control, the paper's experiment and ours with its verdict, the paper law column when the
    campaign ran it, and where the rod went (end stops, soft limits)."""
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
            verdict(checks.get(f"{tag}.simulation.{key}.paper")),
            fmt(sim.reference[key] if sim and sim.reference else None, unit, digits),
            verdict(checks.get(f"{tag}.simulation.{key}.python_control")),
            fmt(paper["experiment"].get(key), unit, digits) if key in paper["experiment"] else "-",
            fmt(exp.values[key] if exp else None, unit, digits),
            verdict(checks.get(f"{tag}.step.{key}")),
        ]
        if law is not None:
            row.append(fmt(law.values[key], unit, digits))
        rows.append(tuple(row))
    stroke = ["End stops and soft limits", "-", _strokes(sim), "-", "-", "-", "-", _strokes(exp)]
    stroke.append(verdict(checks.get(f"{tag}.step.stroke")))
    if law is not None:
        stroke.append(_strokes(law))
    rows.append(tuple(stroke))
    headers = [
        "Specification",
        "Paper: simulation",
        "Ours: simulation (linear plant)",
        "Sim vs paper",
        "python-control reference",
        "Sim vs python-control",
        "Paper: experiment",
        "Ours: experiment",
        "Experiment vs paper",
    ]
    if law is not None:
        headers.append("Ours: paper law (not gated)")
    return Table(tuple(headers), tuple(rows), caption, verdict_columns=(3, 5, 8))


def _triple(step: SweepStep | None) -> str:
    if step is None:
        return "n/a"
    if step.metrics is None:
        return step.error or "n/a"
    m = step.metrics
    rise = m.rise_s if math.isfinite(m.rise_s) else math.inf
    settling = m.settling_s if math.isfinite(m.settling_s) else math.inf
    text = f"{fmt(rise, 's', 2)} / {fmt(settling, 's', 2)} / {fmt(m.ess_pct, '%', 3)}"
    return f"{text} (FAIL: {step.invalid})" if step.invalid else text


def _step_verdicts(step: SweepStep | None, paper: Mapping[str, float]) -> list[str]:
    """A step of the gated column within the worst-case bound (every step within it is what the worst-case
    check asks), or why it counts as never."""
    if step is None:
        return ["MISS", "MISS", "-"]
    if step.failed:
        return ["FAIL", "FAIL", "-"]
    out = []
    for f in ("rise_s", "settling_s"):
        value = getattr(step.metrics, f)
        ok = math.isfinite(value) and abs(value - paper[f]) <= SWEEP_WORST_REL * paper[f]
        out.append("pass" if ok else "MISS")
    return [*out, "-"]


def sweep_table(
    caption: str,
    tag: str,
    quantity: str,
    sweeps: Mapping[str, SweepSummary],
    unit: str,
    paper: Mapping[str, float],
    checks: Mapping[str, Check],
) -> Table:
    """Every step of a sweep, per direction, rise / settling / e_ss per column, each direction's median and
    worst rows, and the experiment's verdicts: a step within the worst-case bound, the median and worst
    checks on their rows."""
    columns = list(sweeps)
    gated = sweeps.get("experiment")
    rows = []
    for d in DIRECTIONS:
        way = direction_name(quantity, d)
        order = [s for s in next(iter(sweeps.values())).steps if s.direction in (d, 0)]
        for step in order:
            cells = [f"{step.label} ({way})", f"{fmt(step.start, unit, 1)} -> {fmt(step.target, unit, 1)}"]
            for column in columns:
                match = [s for s in sweeps[column].steps if s.label == step.label]
                cells.append(_triple(match[0] if match else None))
            exp = [s for s in gated.steps if s.label == step.label] if gated is not None else []
            cells.extend(_step_verdicts(exp[0] if exp else None, paper))
            rows.append(tuple(cells))
        for stat in ("median", "worst"):
            cells = [f"{stat}, {way}", ""]
            for column in columns:
                figs = sweeps[column].by_direction.get(d, {})
                parts = []
                for f, u, digits in (("rise_s", "s", 2), ("settling_s", "s", 2), ("ess_pct", "%", 3)):
                    fig = figs.get(f)
                    if fig is None:
                        parts.append("n/a")
                        continue
                    value = fig.median if stat == "median" else fig.worst
                    parts.append(fmt(value, u, digits) + (f" ({fig.worst_step})" if stat == "worst" else ""))
                cells.append(" / ".join(parts))
            for f in ("rise_s", "settling_s", "ess_pct"):
                cells.append(verdict(checks.get(f"{tag}.sweep.{d:+d}.{f}.{stat}")))
            rows.append(tuple(cells))
    headers = (
        "Step",
        "From -> to",
        *(f"{COLUMN_TITLES.get(c, c)}: rise / settling / e_ss" for c in columns),
        "Experiment rise",
        "Experiment settling",
        "Experiment e_ss",
    )
    first = 2 + len(columns)
    return Table(headers, tuple(rows), caption, verdict_columns=(first, first + 1, first + 2))


def levels_table(caption: str, levels: Mapping[str, LevelsSummary], check: Check | None) -> Table:
    """The steady-state error at every level of a multistep experiment, one column per result column, and the
    median (the gated figure) with its verdict."""
    columns = list(levels)
    labels = dict.fromkeys(label for c in columns for label in levels[c].labels)
    rows = []
    for label in labels:
        cells = [label]
        for column in columns:
            values = dict(zip(levels[column].labels, levels[column].ess_pct, strict=True))
            cells.append(fmt(values.get(label), "%", 3))
        cells.append("-")
        rows.append(tuple(cells))
    median = ["median"]
    for column in columns:
        values = sorted(v if math.isfinite(v) else math.inf for v in levels[column].ess_pct)
        if not values:
            median.append("n/a")
            continue
        mid = len(values) // 2
        median.append(fmt(values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid]), "%", 3))
    median.append(verdict(check))
    rows.append(tuple(median))
    headers = ("Level", *(COLUMN_TITLES.get(c, c) for c in columns), "Experiment verdict")
    return Table(headers, tuple(rows), caption, verdict_columns=(len(columns) + 1,))


def deflection_table(
    rows: Sequence[DeflectionRow],
    delays_s: Sequence[float],
    checks: Mapping[str, Check],
    paper_law: Sequence[DeflectionRow] = (),
) -> Table:
    """Table 3: theory, the paper's two real-time columns, ours read from the samples (peak, at delays) with
    the verdict, the fitted static deflection as a labelled extra with its residual, and the paper law's
    peak."""
    paper = {p["ks_n_per_mm"]: p for p in paper_data.TABLE3_DEFLECTION}
    law = {r.ks_n_per_mm: r for r in paper_law}
    out = []
    for r in rows:
        p = paper.get(r.ks_n_per_mm, {})
        ni = p.get("ni_mm")
        error = 100.0 * (r.peak_mm - ni) / ni if ni else math.nan
        check = checks.get(f"table3.{r.ks_n_per_mm:g}")
        cells = [
            f"{r.ks_n_per_mm:g} N/mm",
            fmt(r.theory_mm, "mm", 2),
            fmt(ni, "mm", 2),
            fmt(p.get("embedded_mm"), "mm", 2),
            fmt(r.peak_mm, "mm", 2) + (f" (FAIL: {r.invalid})" if r.invalid else ""),
            fmt(error, "%", 1),
            verdict(check) if check is not None else "- (no paper value)",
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
        "Verdict",
        "Peak at",
        *(f"Ours: at {d:g} s" for d in delays_s),
        "Extra, fitted: static deflection (integrator decay fitted out)",
    ]
    if law:
        headers.append("Paper law: peak (not gated)")
    return Table(
        tuple(headers),
        tuple(out),
        "Table 3: deflection under the mass, read from the samples",
        verdict_columns=(6,),
    )


def statements_table(statements: Sequence[Statement], checks: Sequence[Check]) -> Table:
    """The paper's qualitative observations, whether the samples bear them out, the evidence, the verdict."""
    by_text = {c.name: c for c in checks}
    rows = tuple(
        (
            s.text,
            "n/a" if s.holds is None else ("true" if s.holds else "false"),
            s.evidence + (f" (FAIL: {s.invalid})" if s.invalid else ""),
            verdict(by_text.get(s.text)),
        )
        for s in statements
    )
    return Table(
        ("The paper says", "Here", "Evidence", "Verdict"),
        rows,
        "Figures 16-17: the paper's observations",
        verdict_columns=(3,),
    )


def _value_cell(c: Check) -> str:
    if c.unit == "":
        return "n/a" if math.isnan(c.value) else ("true" if c.value else "false")
    if c.unit == "samples":
        return "n/a" if math.isnan(c.value) else f"{c.value:g} samples"
    return fmt(c.value, c.unit, 2)


def checks_table(checks: Sequence[Check]) -> Table:
    """The scorecard: each figure of the paper campaign with ours, the paper's, the value held against the
    target, the verdict and what lies behind it."""
    rows = []
    for c in checks:
        rows.append(
            (
                c.section,
                c.name,
                _value_cell(c),
                c.target,
                "pass" if c.passed else "MISS",
                c.note,
            )
        )
    passed = sum(c.passed for c in checks)
    return Table(
        ("Part", "Figure", "Value", "Target", "Verdict", "Ours, the paper's, and why"),
        tuple(rows),
        f"Fidelity scorecard: {passed} of {len(checks)} figures of the paper campaign within target",
        verdict_columns=(4,),
    )


def stroke_cell(stroke: Mapping[str, object] | StrokeReading | None) -> str:
    """A run's end stops and soft limits for the runs table."""
    if stroke is None:
        return "n/a"
    if isinstance(stroke, StrokeReading):
        return stroke.short()
    reason = str(stroke.get("reason") or "")
    lo, hi = stroke.get("position_min_mm"), stroke.get("position_max_mm")
    span = f"{lo:.2f}-{hi:.2f} mm" if isinstance(lo, float) and isinstance(hi, float) else ""
    return f"FAIL: {reason}" if reason else f"ok ({span})"
