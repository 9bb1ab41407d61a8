"""The fidelity scorecard: every figure of the paper campaign held against the paper, its value, target and
verdict.

The list of figures is fixed by the paper, not by what a campaign happened to run: a figure whose
experiment a campaign lacks, or whose runs did not complete, is a miss with the reason, never a smaller
denominator. Every value is read from the samples (docs/paper.md, "Fidelity"):

- Tables 1 and 2, simulation column: against the paper's simulation column (with the reason beside a figure
  the paper's stated parameters cannot give, ``paper_data.SIMULATION_REASONS``) and against an independent
  python-control simulation of the same law (which checks our implementation, not the paper);
- Tables 1 and 2, experiment column, on the table's step as the campaign states it: rise and settling
  against the paper's experiment, e_ss, the overshoot the paper reports none of, and for Table 1 whether
  the rod stayed off the end stops and within the soft limits;
- the same tables over the sweep of steps, per direction: median and worst case of rise and settling, the
  median e_ss;
- the e_ss bound at the levels of the multistep figures (13; 12 and 15);
- Table 3's peak deflection at each of the paper's ks;
- Figures 16-17: the paper's observations that can be false (bench.report.statements).

A run that reached an end stop or left SOFT_MIN..SOFT_MAX fails every figure read from it, with the
reason. The ``paper_law`` column is reported beside the experiment and never gated.

Pure functions of the report's tables; no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

from bench.report import paper_data
from bench.report.analysis import DeflectionRow, LevelsSummary, StepSummary
from bench.report.statements import Statement
from bench.report.sweeps import DIRECTIONS, SweepFigure, SweepSummary, direction_name

SIMULATION_REL: float = 0.01
"""The simulation column (linear plant) equals an independent python-control simulation to 1 %."""

SIMULATION_PAPER_REL: float = 0.10
"""The simulation column within 10 % of the paper's simulation column: the same linear models and law, so
only the step amplitude and the paper's unstated details separate them."""

STEP_REL: float = 0.30
"""Rise and settling time of the experiment on the table's step within 30 % of the paper's experiment."""

SWEEP_MEDIAN_REL: float = 0.30
"""Rise and settling time, median over a direction's steps, within 30 % of the paper's experiment."""

SWEEP_WORST_REL: float = 0.50
"""Rise and settling time of a direction's worst step within 50 % of the paper's experiment."""

ESS_PCT: float = 0.1
"""Steady-state error under 0.1 % (the paper's Table 1 and 2 give 0.01-0.08 %)."""

OVERSHOOT_PCT: float = 5.0
"""The paper reports "no overshoot" (section 7.1): at most 5 % of the step on the table's step."""

TABLE3_PEAK_REL: float = 0.10
"""Table 3: the peak deflection read from the samples within 10 % of the paper's measured (NI) value."""

GATED_COLUMN = "experiment"
"""The column whose figures are held against the paper's experiment."""

TIMINGS: tuple[tuple[str, str], ...] = (("rise_s", "rise"), ("settling_s", "settling"))


@dataclass(frozen=True)
class Check:
    """One figure of the scorecard with its value, target and verdict."""

    name: str
    value: float
    """What the target is held against: a deviation from the paper (%), an error or overshoot (%), a count
    of samples, or a statement (1 true, 0 false); NaN when it could not be read, +inf for never."""
    target: str
    passed: bool
    unit: str = "%"
    """Unit of ``value``: "%", "samples" or "" (a statement)."""
    note: str = ""
    """What lies behind the value (ours and the paper's, the worst step, the reason for a miss)."""
    key: str = ""
    """A stable identifier (``table1.sweep.-1.rise_s.median``), for the tables that show this verdict."""
    section: str = ""
    """The part of the paper it belongs to ("Table 1", "Figures 16-17", ...)."""
    ours: float = math.nan
    """Our figure itself (s, %, mm) where the value is a deviation from the paper's; NaN otherwise."""
    paper: float = math.nan
    """The paper's figure it is held against, same unit as ``ours``."""


def _rel(value: float, target: float) -> float:
    if not math.isfinite(value):
        return math.inf
    return abs(value - target) / abs(target) if target else math.inf


def _fmt(value: float, unit: str) -> str:
    if math.isnan(value):
        return "n/a"
    return "never" if math.isinf(value) else f"{value:.3f} {unit}".strip()


def _missing(key: str, section: str, name: str, target: str, why: str, unit: str = "%") -> Check:
    return Check(name, math.nan, target, False, unit, f"not measured: {why}", key, section)


def _relative(
    key: str,
    section: str,
    name: str,
    ours: float,
    paper: float,
    rel: float,
    *,
    note: str = "",
    invalid: str = "",
) -> Check:
    """|ours - paper| / paper within ``rel``; a figure that never happened (+inf) or cannot be read misses."""
    deviation = _rel(ours, paper)
    passed = deviation <= rel and not invalid
    said = f"ours {_fmt(ours, 's')}, paper {paper:g} s" + (f"; {note}" if note else "")
    if invalid:
        said = f"FAIL: {invalid}; {said}"
    value = math.nan if math.isnan(ours) else deviation * 100
    return Check(name, value, f"within {rel * 100:g} %", passed, "%", said, key, section, ours, paper)


def _below(
    key: str,
    section: str,
    name: str,
    value: float,
    bound: float,
    *,
    strict: bool,
    note: str = "",
    invalid: str = "",
) -> Check:
    """``value`` (a percentage) under ``bound`` (``strict``) or at most it."""
    within = value < bound if strict else value <= bound
    passed = math.isfinite(value) and within and not invalid
    said = f"FAIL: {invalid}" + (f"; {note}" if note else "") if invalid else note
    target = f"{'<' if strict else '<='} {bound:g} %"
    return Check(name, value, target, passed, "%", said, key, section, value)


def _why_no_table(experiment: str | None, table: Mapping[str, StepSummary], column: str, what: str) -> str:
    if experiment is None:
        return f"the campaign names no experiment for {what} ([report] in its file)"
    summary = table.get(column)
    if summary is None:
        return f"experiment '{experiment}' has no run in the {column} column"
    return "; ".join(summary.failed) or f"experiment '{experiment}' has no completed {column} run"


def _simulation_checks(
    tag: str, label: str, experiment: str | None, table: Mapping[str, StepSummary], paper: Mapping[str, float]
) -> list[Check]:
    """The simulation column against the paper's simulation column and against python-control."""
    sim = table.get("simulation")
    usable = sim is not None and sim.repeats > 0
    out: list[Check] = []
    for f, what in TIMINGS:
        key, name = f"{tag}.simulation.{f}.paper", f"{label} simulation {what} vs the paper's simulation"
        target = f"within {SIMULATION_PAPER_REL * 100:g} %"
        if not usable:
            out.append(
                _missing(key, label, name, target, _why_no_table(experiment, table, "simulation", label))
            )
            continue
        assert sim is not None
        check = _relative(
            key, label, name, sim.values[f], paper[f], SIMULATION_PAPER_REL, invalid=sim.invalid
        )
        out.append(_with_reason(check, tag, f))
    key, name = (
        f"{tag}.simulation.ess_pct.paper",
        f"{label} simulation e_ss (paper's simulation {paper['ess_pct']:g} %)",
    )
    if not usable:
        out.append(
            _missing(
                key, label, name, f"< {ESS_PCT:g} %", _why_no_table(experiment, table, "simulation", label)
            )
        )
    else:
        assert sim is not None
        ess = _below(key, label, name, sim.values["ess_pct"], ESS_PCT, strict=True, invalid=sim.invalid)
        out.append(_with_reason(ess, tag, "ess_pct"))
    for f, what in TIMINGS:
        key, name = f"{tag}.simulation.{f}.python_control", f"{label} simulation {what} vs python-control"
        target = f"within {SIMULATION_REL * 100:g} %"
        if not usable:
            out.append(
                _missing(key, label, name, target, _why_no_table(experiment, table, "simulation", label))
            )
        elif sim is not None and sim.reference is None:
            out.append(
                _missing(key, label, name, target, sim.reference_note or "no python-control reference")
            )
        elif sim is not None and sim.reference is not None:
            rel = _rel(sim.values[f], sim.reference[f])
            if math.isinf(sim.values[f]) and math.isinf(sim.reference[f]):
                rel = 0.0  # both never: the implementation agrees with its reference
            out.append(
                Check(
                    name,
                    rel * 100,
                    target,
                    rel <= SIMULATION_REL and not sim.invalid,
                    "%",
                    f"ours {_fmt(sim.values[f], 's')}, python-control {_fmt(sim.reference[f], 's')}",
                    key,
                    label,
                    sim.values[f],
                )
            )
    return out


def _with_reason(check: Check, tag: str, field: str) -> Check:
    """A simulation figure that misses gets the reason docs/paper.md gives, when it gives one."""
    reason = paper_data.SIMULATION_REASONS.get((tag, field))
    if check.passed or reason is None or check.note.startswith("FAIL"):
        return check
    return replace(check, note="; ".join(p for p in (check.note, f"why: {reason}") if p))


def _step_checks(
    tag: str,
    label: str,
    experiment: str | None,
    table: Mapping[str, StepSummary],
    paper: Mapping[str, float],
    *,
    stroke: bool,
) -> list[Check]:
    """The experiment column on the table's own step, as the campaign states it."""
    exp = table.get(GATED_COLUMN)
    usable = exp is not None and exp.repeats > 0
    why = "" if usable else _why_no_table(experiment, table, GATED_COLUMN, label)
    invalid = exp.invalid if exp is not None else ""
    out: list[Check] = []
    for f, what in TIMINGS:
        key, name = f"{tag}.step.{f}", f"{label} {what} on the table's step vs the paper"
        if not usable:
            out.append(_missing(key, label, name, f"within {STEP_REL * 100:g} %", why))
        else:
            assert exp is not None
            out.append(_relative(key, label, name, exp.values[f], paper[f], STEP_REL, invalid=invalid))
    key, name = f"{tag}.step.ess_pct", f"{label} e_ss on the table's step (paper {paper['ess_pct']:g} %)"
    if not usable:
        out.append(_missing(key, label, name, f"< {ESS_PCT:g} %", why))
    else:
        assert exp is not None
        out.append(_below(key, label, name, exp.values["ess_pct"], ESS_PCT, strict=True, invalid=invalid))
    key, name = f"{tag}.step.overshoot_pct", f"{label} overshoot on the table's step (paper: none)"
    if not usable:
        out.append(_missing(key, label, name, f"<= {OVERSHOOT_PCT:g} %", why))
    else:
        assert exp is not None
        out.append(
            _below(
                key, label, name, exp.values["overshoot_pct"], OVERSHOOT_PCT, strict=False, invalid=invalid
            )
        )
    if stroke:
        key, name = (
            f"{tag}.step.stroke",
            f"{label} table's step: off the end stops, within SOFT_MIN..SOFT_MAX",
        )
        if exp is None or not exp.strokes:
            out.append(_missing(key, label, name, "0 samples", why or "no samples", unit="samples"))
        else:
            bad = [s for s in exp.strokes if not s.ok]
            count = sum(s.end_stop_samples + s.outside_soft_samples for s in exp.strokes)
            lowest = min(s.position_min_mm for s in exp.strokes)
            highest = max(s.position_max_mm for s in exp.strokes)
            note = (
                "FAIL: " + "; ".join(s.reason() for s in bad)
                if bad
                else f"lowest {lowest:.2f} mm, highest {highest:.2f} mm"
            )
            out.append(Check(name, float(count), "0 samples", not bad, "samples", note, key, label))
    return out


def _sweep_checks(
    tag: str,
    label: str,
    quantity: str,
    experiment: str | None,
    sweep: Mapping[str, SweepSummary],
    paper: Mapping[str, float],
) -> list[Check]:
    """Per direction: median and worst case of rise and settling, and the median e_ss."""
    swept = sweep.get(GATED_COLUMN)
    out: list[Check] = []
    for d in DIRECTIONS:
        way = direction_name(quantity, d)
        figures: Mapping[str, SweepFigure] = swept.by_direction.get(d, {}) if swept is not None else {}
        n = len(figures["rise_s"].values) if figures else 0
        if experiment is None:
            why = f"the campaign names no sweep for {label} ([report] {tag}_sweep)"
        elif swept is None:
            why = f"sweep '{experiment}' has no run in the {GATED_COLUMN} column"
        else:
            why = f"sweep '{experiment}' has no {way} step"
        mine = [] if swept is None else [s for s in swept.steps if s.direction in (d, 0)]
        failed = {s.label: s.failed for s in mine if s.failed}
        for f, what in TIMINGS:
            for stat, rel in (("median", SWEEP_MEDIAN_REL), ("worst", SWEEP_WORST_REL)):
                key = f"{tag}.sweep.{d:+d}.{f}.{stat}"
                name = f"{label} sweep, {way}: {what}, {stat} of {n} steps vs the paper"
                if n == 0:
                    out.append(_missing(key, label, name, f"within {rel * 100:g} %", why))
                    continue
                fig = figures[f]
                value = fig.median if stat == "median" else fig.worst
                note = "" if stat == "median" else f"at {fig.worst_step}"
                if stat == "worst" and fig.worst_step in failed:
                    note += f" (FAIL: {failed[fig.worst_step]})"
                elif stat == "median" and failed:
                    note = "counted as never: " + "; ".join(f"{k} ({v})" for k, v in failed.items())
                out.append(_relative(key, label, name, value, paper[f], rel, note=note))
        key = f"{tag}.sweep.{d:+d}.ess_pct.median"
        name = f"{label} sweep, {way}: e_ss, median of {n} steps"
        if n == 0:
            out.append(_missing(key, label, name, f"< {ESS_PCT:g} %", why))
        else:
            fig = figures["ess_pct"]
            out.append(
                _below(
                    key,
                    label,
                    name,
                    fig.median,
                    ESS_PCT,
                    strict=True,
                    note=f"worst {_fmt(fig.worst, '%')} at {fig.worst_step}",
                )
            )
    return out


def _levels_check(key: str, label: str, name: str, levels: LevelsSummary | None, kind: str) -> Check:
    """The e_ss bound at a multistep experiment's levels: their median, the worst beside it."""
    target = f"< {ESS_PCT:g} %"
    if levels is None:
        return _missing(
            key, label, name, target, f"the campaign has no {kind} experiment in the {GATED_COLUMN} column"
        )
    if not levels.ess_pct:
        return _missing(key, label, name, target, levels.invalid or "no completed run")
    values = sorted(v if math.isfinite(v) else math.inf for v in levels.ess_pct)
    mid = len(values) // 2
    median = values[mid] if len(values) % 2 else 0.5 * (values[mid - 1] + values[mid])
    k = max(
        range(len(levels.ess_pct)),
        key=lambda i: levels.ess_pct[i] if math.isfinite(levels.ess_pct[i]) else math.inf,
    )
    worst = _fmt(levels.ess_pct[k], "%")
    note = f"median of {len(values)} levels of '{levels.experiment}'; worst {worst} at {levels.labels[k]}"
    return _below(key, label, name, median, ESS_PCT, strict=True, note=note, invalid=levels.invalid)


def _table3_checks(rows: Sequence[DeflectionRow], experiment: str | None) -> list[Check]:
    ours = {row.ks_n_per_mm: row for row in rows}
    out = []
    for paper in paper_data.TABLE3_DEFLECTION:
        ks, ni = paper["ks_n_per_mm"], paper["ni_mm"]
        key, name = f"table3.{ks:g}", f"Table 3 ks {ks:g} N/mm peak deflection vs the paper (NI)"
        target = f"within {TABLE3_PEAK_REL * 100:g} %"
        row = ours.get(ks)
        if row is None:
            why = (
                "the campaign names no compliance-with-mass experiment ([report] table3)"
                if experiment is None
                else f"no completed run of '{experiment}' at ks {ks:g} N/mm"
            )
            out.append(_missing(key, "Table 3", name, target, why))
            continue
        rel = _rel(row.peak_mm, ni)
        note = f"ours {row.peak_mm:.2f} mm, paper {ni:g} mm (m g / ks {row.theory_mm:.2f} mm)"
        if row.invalid:
            note = f"FAIL: {row.invalid}; {note}"
        out.append(
            Check(
                name,
                rel * 100,
                target,
                rel <= TABLE3_PEAK_REL and not row.invalid,
                "%",
                note,
                key,
                "Table 3",
                row.peak_mm,
                ni,
            )
        )
    return out


def _statement_checks(statements: Sequence[Statement]) -> list[Check]:
    out = []
    for i, s in enumerate(statements):
        note = s.evidence if s.holds is not None else f"not decided: {s.evidence}"
        if s.invalid:
            note = f"FAIL: {s.invalid}; {note}"
        value = math.nan if s.holds is None else float(s.holds)
        out.append(
            Check(
                s.text,
                value,
                "true",
                bool(s.holds) and not s.invalid,
                "",
                note,
                f"figures16_17.{i}",
                "Figures 16-17",
            )
        )
    return out


def scorecard(
    *,
    table1: Mapping[str, StepSummary],
    table2: Mapping[str, StepSummary],
    sweep1: Mapping[str, SweepSummary],
    sweep2: Mapping[str, SweepSummary],
    experiments: Mapping[str, str | None],
    position_levels: LevelsSummary | None,
    force_levels: LevelsSummary | None,
    table3: Sequence[DeflectionRow],
    statements: Sequence[Statement],
) -> list[Check]:
    """Every figure of the paper campaign, in report order (a figure not measured is a miss, not absent).

    ``experiments`` names the experiment behind each table (``table1``, ``table1_sweep``, ``table2``,
    ``table2_sweep``, ``table3``), None where the campaign has none.
    """
    t1, t2 = paper_data.TABLE1_POSITION, paper_data.TABLE2_FORCE
    return [
        *_simulation_checks("table1", "Table 1", experiments.get("table1"), table1, t1["simulation"]),
        *_step_checks("table1", "Table 1", experiments.get("table1"), table1, t1["experiment"], stroke=True),
        *_sweep_checks(
            "table1", "Table 1", "position", experiments.get("table1_sweep"), sweep1, t1["experiment"]
        ),
        *_simulation_checks("table2", "Table 2", experiments.get("table2"), table2, t2["simulation"]),
        *_step_checks("table2", "Table 2", experiments.get("table2"), table2, t2["experiment"], stroke=False),
        *_sweep_checks(
            "table2", "Table 2", "force", experiments.get("table2_sweep"), sweep2, t2["experiment"]
        ),
        _levels_check(
            "figure13.ess_pct",
            "Figure 13",
            "Figure 13 position multistep: e_ss, median of its levels",
            position_levels,
            "position_multistep",
        ),
        _levels_check(
            "figures12_15.ess_pct",
            "Figures 12, 15",
            "Figures 12 and 15 force multistep: e_ss, median of its levels",
            force_levels,
            "force_multistep",
        ),
        *_table3_checks(table3, experiments.get("table3")),
        *_statement_checks(statements),
    ]


def by_key(checks: Sequence[Check]) -> dict[str, Check]:
    """The checks by their key, for the tables that show a verdict beside a figure."""
    return {c.key: c for c in checks}


def verdict(check: Check | None) -> str:
    """A table cell's verdict: pass, MISS, or "-" where no check reads the figure."""
    if check is None:
        return "-"
    return "pass" if check.passed else "MISS"
