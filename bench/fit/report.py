"""The fit report: ``fit_report.md`` for people, ``fit_report.json`` for programs (the same facts).

It states the target, the search (evaluations, population, seed, wall time), the best plant's figures
(fitted and held out, each against the paper's value with its verdict), its parameters against their
physical ranges (a value at a range's end is marked: the range may be what stops the fit), the
sensitivity ranking, the loss reached against the evaluations spent, and the Pareto front of the fitted
figure groups over every evaluation (the trade-off between them, when no candidate meets all).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

from bench.fit.optimise import Journal, Record, SearchSettings
from bench.fit.space import Space

REPORT_MD = "fit_report.md"
REPORT_JSON = "fit_report.json"
AT_LIMIT = 0.01
"""A value within this fraction of its range's width of an end is at the limit."""
PARETO_ROWS = 12


def group_of(name: str) -> str:
    """The figure group a figure belongs to (its leading words: "Table 1", "Table 3", "eq 6", ...)."""
    words = name.split()
    return " ".join(words[:2]) if len(words) >= 2 else name


def group_penalties(figures: Sequence[Mapping[str, Any]], role: str = "fit") -> dict[str, float]:
    """Each group's summed penalty over the figures of ``role``."""
    out: dict[str, float] = {}
    for f in figures:
        if f.get("role", "fit") == role:
            out[group_of(f["name"])] = out.get(group_of(f["name"]), 0.0) + float(f["penalty"])
    return out


def pareto_front(records: Sequence[Record]) -> list[tuple[Record, dict[str, float]]]:
    """The evaluations no other evaluation beats in every fitted group at once, by total loss. An
    evaluation stopped early (``partial``: its later groups never measured) is left out: its missing
    groups are unknown, not lost."""
    rows = [(r, group_penalties(r.result.get("figures", []))) for r in records if not r.result.get("partial")]
    rows = [(r, g) for r, g in rows if g and math.isfinite(r.loss)]
    groups = sorted({k for _, g in rows for k in g})
    vectors = [[g.get(k, math.inf) for k in groups] for _, g in rows]
    front = []
    for i, v in enumerate(vectors):
        dominated = any(
            all(a <= b for a, b in zip(w, v, strict=True)) and any(a < b for a, b in zip(w, v, strict=True))
            for j, w in enumerate(vectors)
            if j != i
        )
        if not dominated:
            front.append(rows[i])
    front.sort(key=lambda rg: rg[0].loss)
    return front


def _fmt(value: Any, unit: str = "") -> str:
    if isinstance(value, str):
        return value
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "not measured"
    if isinstance(value, float) and math.isinf(value):
        return "never"
    text = f"{value:.4g}"
    return f"{text} {unit}".strip()


def _target(f: Mapping[str, Any]) -> str:
    how, t, tol, unit = f["how"], f["target"], f["tolerance"], f.get("unit", "")
    if how == "relative":
        return f"{_fmt(t, unit)} +-{tol:.0%}"
    if how == "absolute":
        return f"{_fmt(t, unit)} +-{tol:g}"
    if how == "at_most":
        return f"<= {_fmt(t, unit)}"
    if how == "at_least":
        return f">= {_fmt(t, unit)}"
    return "true"


def figure_rows(figures: Sequence[Mapping[str, Any]], role: str) -> list[str]:
    lines = ["| figure | target | measured | verdict | penalty |", "|---|---|---|---|---|"]
    for f in figures:
        if f.get("role") != role:
            continue
        value = f["value"]
        shown = (
            ("true" if value >= 0.5 else "false")
            if f["how"] == "true" and isinstance(value, float)
            else value
        )
        verdict = "green" if f["within"] else "**red**"
        measured = _fmt(shown, f.get("unit", ""))
        lines.append(f"| {f['name']} | {_target(f)} | {measured} | {verdict} | {f['penalty']:.3g} |")
    return lines


def _parameter_rows(space: Space, x: Sequence[float]) -> list[str]:
    lines = ["| parameter | value | physical range | at a limit | source |", "|---|---|---|---|---|"]
    values = space.values(x)
    for dim in space.dimensions:
        value = values[dim.name]
        if dim.scale == "choice":
            lines.append(f"| {dim.name} | {value} | {' / '.join(dim.choices)} | - | {dim.source} |")
            continue
        at = dim.unit(value)
        limit = "low" if at <= AT_LIMIT else "high" if at >= 1.0 - AT_LIMIT else ""
        span = f"{dim.low:g} .. {dim.high:g} ({dim.scale})"
        lines.append(f"| {dim.name} | {value:.4g} | {span} | {limit} | {dim.source} |")
    return lines


def _progress_rows(journal: Journal) -> list[str]:
    records = sorted(journal.records.values(), key=lambda r: r.index)
    if not records:
        return []
    marks = sorted({min(len(records), m) for m in (1, 10, 50, 100, 250, 500, 1000, 2000, 4000, len(records))})
    lines = ["| evaluations | best loss so far |", "|---|---|"]
    best = math.inf
    k = 0
    for m in marks:
        while k < m:
            best = min(best, records[k].loss)
            k += 1
        lines.append(f"| {m} | {best:.4g} |")
    return lines


def write(
    out: Path,
    *,
    target: tuple[str, str],
    space: Space,
    best: Record,
    final: Mapping[str, Any],
    ranking: Sequence[Any],
    journal: Journal,
    settings: SearchSettings,
    wall_s: float,
    plant_file: Path,
    from_journal: int = 0,
) -> tuple[Path, Path]:
    """Write the report's two files into ``out``; their paths. ``wall_s`` is the last run's wall time,
    ``from_journal`` how many evaluations it found in the journal of an earlier run (a resumed fit)."""
    figures = final.get("figures") or best.result.get("figures", [])
    front = pareto_front(list(journal.records.values()))
    lines = [
        *_summary_lines(target, space, best, final, journal, settings, wall_s, plant_file, from_journal),
        *_figure_sections(figures),
        *["## Parameters", "", *_parameter_rows(space, best.x), ""],
        *_sensitivity_section(ranking),
        *["## Search", "", *_progress_rows(journal), ""],
        *_pareto_section(front),
    ]
    md = out / REPORT_MD
    md.write_text("\n".join(lines), encoding="utf-8")
    data = {
        "target": list(target),
        "plant_file": plant_file.name,
        "settings": asdict(settings),
        "evaluations": len(journal.records),
        "wall_s": wall_s,
        "from_journal": from_journal,
        "best": {"loss": best.loss, "index": best.index, "values": space.values(best.x), "x": best.x},
        "final": dict(final),
        "sensitivity": [s.as_dict() for s in ranking],
        "pareto": [{"index": r.index, "loss": r.loss, "groups": g} for r, g in front],
    }
    js = out / REPORT_JSON
    js.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    return md, js


def _summary_lines(
    target: tuple[str, str],
    space: Space,
    best: Record,
    final: Mapping[str, Any],
    journal: Journal,
    settings: SearchSettings,
    wall_s: float,
    plant_file: Path,
    from_journal: int,
) -> list[str]:
    """The title and the search in a few bullets: plant file, search settings, wall time, best loss, and
    the best plant's failures when it has any."""
    n = len(space.dimensions)
    evaluations = len(journal.records)
    per_eval = [r.wall_s for r in journal.records.values() if r.wall_s]
    lines = [
        f"# Plant fit: {target[0]} target",
        "",
        f"- plant file: `{plant_file.name}` (give it to any command as `--plant-params {plant_file.name}`)",
        f"- search: differential evolution, seed {settings.seed}, {n} parameters, population "
        f"{settings.population(n)}, {evaluations} evaluations"
        + (f" (budget {settings.budget})" if settings.budget else ""),
        (
            f"- wall time: {wall_s / 60:.1f} min in all; one evaluation "
            if not from_journal
            else f"- wall time: {wall_s / 60:.1f} min in the last run, which found {from_journal} "
            "evaluations in the journal of an earlier one (that run's time not counted); one evaluation "
        )
        + f"{sum(per_eval) / max(1, len(per_eval)):.2f} s of a worker on average (a losing candidate stops "
        "early)",
        "- best loss (the fitted figures' summed penalties; 1 = one figure at its tolerance): "
        f"{best.loss:.4g}; measured again with the held-out figures: {final.get('loss', math.nan):.4g}",
    ]
    failures = final.get("failures") or []
    if failures:
        lines.append(f"- the best plant's failures: {'; '.join(failures)}")
    return lines


def _figure_sections(figures: Sequence[Mapping[str, Any]]) -> list[str]:
    """The figures by role: fitted, held out (measured on the fitted plant only), reported beside them;
    a role no figure has gets no section."""
    lines = ["", "## Fitted figures", "", *figure_rows(figures, "fit"), ""]
    if any(f.get("role") == "held_out" for f in figures):
        lines += [
            "## Held-out figures (measured on the fitted plant, not fitted)",
            "",
            *figure_rows(figures, "held_out"),
            "",
        ]
    if any(f.get("role") == "report" for f in figures):
        lines += ["## Reported beside them", "", *figure_rows(figures, "report"), ""]
    return lines


def _sensitivity_section(ranking: Sequence[Any]) -> list[str]:
    """The sensitivity ranking around the best plant, with how to read it (none without a ranking)."""
    if not ranking:
        return []
    return [
        "## Sensitivity ranking",
        "",
        "Around the best plant (+-10 % of each value, a Latin hypercube): `effect` is how far the loss "
        "moves when the parameter alone crosses that box (an additive model fitted by backfitting), "
        "`share` the part of the loss's variance it explains; `determined` when the effect reaches the "
        "target's threshold (the paper's: 1, one figure taken to its tolerance; recorded runs: 0.01, a "
        "trace moved by 1 % of its spread).",
        "",
        "| parameter | effect | share | determined |",
        "|---|---|---|---|",
        *[
            f"| {s.name} | {s.effect:.3g} | {s.share:.2f} | {'yes' if s.determined else 'no'} |"
            for s in ranking
        ],
        "",
    ]


def _pareto_section(front: Sequence[tuple[Record, Mapping[str, float]]]) -> list[str]:
    """The first :data:`PARETO_ROWS` of the Pareto front of the fitted groups (none on an empty front)."""
    if not front:
        return []
    groups = sorted({k for _, g in front for k in g})
    return [
        "## Pareto front of the fitted groups",
        "",
        "Evaluations that no other one beats in every group at once (summed penalties per group; 1 = one "
        "figure at its tolerance), the lowest total first.",
        "",
        "| evaluation | loss | " + " | ".join(groups) + " |",
        "|---|---|" + "---|" * len(groups),
        *[
            f"| {r.index} | {r.loss:.3g} | " + " | ".join(f"{g.get(k, math.nan):.3g}" for k in groups) + " |"
            for r, g in front[:PARETO_ROWS]
        ],
        "",
    ]
