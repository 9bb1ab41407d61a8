"""The report of a sweep directory, built from its rows (it can be rebuilt at any time, also mid-sweep):

report.md, report.html  pass rate overall and against each varied parameter, the worst cases with the
                        command that re-runs each as a single campaign, metric quantiles, scatter plots
                        of the criteria's metrics against the parameters, and for a design sweep the
                        Pareto front of settling time, e_ss and control effort
summary.json            the same as data
figures/*.png
rerun/<task id>.toml    each worst case's campaign (parameters and seed written in), for campaign run
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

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
from bench.sweep import analysis, tomlfile
from bench.sweep.layout import SweepDir
from bench.sweep.rows import STATUS_COMPLETED, STATUSES, metric_column, param_column
from bench.sweep.runner import nominal_verdict
from bench.sweep.spec import SweepSpec, run_label

FIGURES_DIR = "figures"
RERUN_DIR = "rerun"
PARETO_DEFAULT_FIELDS: tuple[str, ...] = ("settling_s", "ess_pct", "effort_pwm_rms")
"""A design sweep's default trade-off: settling time against steady-state error and control effort, of the
first run that has all three."""
STEP_FIGURE_FIELDS: tuple[str, ...] = ("settling_s", "ess_pct")
"""Metrics drawn against the parameters when the sweep states no criteria."""
MAX_FIGURES = 12


@dataclass(frozen=True)
class SweepReportFiles:
    markdown: Path
    html: Path
    summary: Path
    figures: tuple[Path, ...]
    reruns: tuple[Path, ...]


def rerun_command(path: Path) -> str:
    """The one command that runs a task's campaign alone (with the campaign's own full report)."""
    return f"pneumo-bench campaign run {path}"


def _num(value: Any, digits: int = 4) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return str(value)
    if isinstance(value, float) and not math.isfinite(value):
        return "NaN"
    return f"{value:.{digits}g}"


def _clean(value: Any) -> Any:
    """JSON-safe: NaN and infinities become null."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, Mapping):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        return _clean(value.item())
    return value


def pareto_metrics(spec: SweepSpec, metrics: Sequence[str]) -> tuple[str, ...]:
    """The trade-off the report draws: the file's ``[report] pareto``, or for a design sweep the default of
    the first run that has it (none otherwise)."""
    if spec.pareto:
        return spec.pareto
    if not spec.varies_design:
        return ()
    known = set(metrics)
    for run in spec.runs():
        names = tuple(f"{run_label(run)}.{f}" for f in PARETO_DEFAULT_FIELDS)
        if all(n in known for n in names):
            return names
    return ()


def _figure_metrics(spec: SweepSpec, metrics: Sequence[str], pareto: Sequence[str]) -> list[str]:
    chosen = [c.metric for c in spec.criteria] + list(pareto)
    if not chosen:
        chosen = [f"{run_label(r)}.{f}" for r in spec.runs() for f in STEP_FIGURE_FIELDS]
    known = set(metrics)
    return list(dict.fromkeys(m for m in chosen if m in known))[:MAX_FIGURES]


def _rate_text(rate: analysis.Rate) -> str:
    if rate.n == 0:
        return "no tasks"
    interval = f"{100 * rate.low:.1f}-{100 * rate.high:.1f} %"
    return f"{rate.passed}/{rate.n} = {100 * rate.rate:.1f} % (95 % interval {interval})"


def build_sweep_report(directory: SweepDir) -> SweepReportFiles:
    """Analyse the rows of ``directory`` and write the report files (see the module docstring)."""
    from bench.sweep import figures as figs
    from bench.sweep.store import read_rows

    spec = directory.load_spec()
    manifest = directory.manifest()
    metrics: list[str] = list(manifest.get("metrics", []))
    table = read_rows(directory.root)
    raw = table.to_pydict() if table.num_rows else {}
    order = sorted(range(table.num_rows), key=lambda i: raw["index"][i])
    cols: dict[str, list[Any]] = {k: [v[i] for i in order] for k, v in raw.items()}
    n = len(order)
    status = cols.get("status", [])
    completed = np.asarray([s == STATUS_COMPLETED for s in status], dtype=bool)
    passed = np.asarray([bool(p) for p in cols.get("passed", [])], dtype=bool)
    metrics = [m for m in metrics if metric_column(m) in cols] + sorted(
        c[len("metric.") :] for c in cols if c.startswith("metric.") and c[len("metric.") :] not in metrics
    )

    def metric_values(name: str) -> np.ndarray:
        return np.asarray(
            [math.nan if v is None else v for v in cols.get(metric_column(name), [None] * n)], float
        )

    nominal = manifest.get("nominal", {})
    nominal_metrics: Mapping[str, Any] = nominal.get("metrics", {})
    warning = nominal_verdict(nominal)
    budget = (
        ""
        if spec.max_tasks is None or spec.tasks == spec.points
        else f" (a budget of {spec.max_tasks} of the design's {spec.points} points, spread over it)"
    )
    blocks: list[Block] = [Heading(1, f"Sweep {spec.name}")]
    if warning is not None:
        title = "Warning: the nominal point fails the sweep's own criteria"
        blocks += [Heading(2, title), Paragraph(warning)]
    blocks += [
        Paragraph(spec.description or "(no description)"),
        Bullets(
            (
                f"Sweep file: {manifest.get('source', spec.path)} (sha256 {spec.sha256})",
                f"Base campaign: {manifest.get('campaign_source', spec.campaign_path)}, column "
                f"'{spec.column}', experiments {', '.join(spec.experiments)}",
                f"Sampler: {spec.sampler}, seed {spec.seed}; {spec.tasks} tasks{budget}, {n} recorded"
                + ("" if n == spec.tasks else f" (the sweep is not finished: sweep resume {directory.root})"),
                f"Code {manifest.get('code_version')}, firmware {manifest.get('firmware_version')}",
                "Criteria: " + ("; ".join(c.label for c in spec.criteria) or "none (passed = completed)"),
            )
        ),
    ]
    summary: dict[str, Any] = {
        "sweep": {"name": spec.name, "file": str(manifest.get("source", spec.path)), "sha256": spec.sha256},
        "tasks": spec.tasks,
        "points": spec.points,
        "max_tasks": spec.max_tasks,
        "nominal_warning": warning,
        "recorded": n,
        "statuses": {s: int(sum(1 for x in status if x == s)) for s in STATUSES},
        "criteria": [c.label for c in spec.criteria],
        "nominal": nominal,
    }

    # --- pass rates ----------------------------------------------------------------------------------
    overall = analysis.pass_rate(passed)
    summary["pass_rate"] = overall
    blocks.append(Heading(2, "Pass rate"))
    blocks.append(
        Paragraph(
            f"Passed: {_rate_text(overall)} of the recorded tasks. Completed {int(completed.sum())}, "
            + ", ".join(f"{s} {summary['statuses'][s]}" for s in STATUSES if s != STATUS_COMPLETED)
            + ". A task that did not complete has not passed. Nominal (the base campaign unvaried): "
            + (
                "passed"
                if nominal.get("passed")
                else f"not passed ({'; '.join(nominal.get('failed_criteria', []))})"
            )
            + "."
        )
    )
    by_param: dict[str, list[analysis.Bin]] = {}
    for p in spec.parameters:
        values = cols.get(param_column(p.name), [])
        if not values:
            continue
        bins = analysis.pass_rate_by(values, passed)
        by_param[p.name] = bins
        blocks.append(
            Table(
                (p.name, "tasks", "passed", "pass rate", "95 % interval"),
                tuple(
                    (
                        b.label,
                        str(b.rate.n),
                        str(b.rate.passed),
                        f"{100 * b.rate.rate:.1f} %" if b.rate.n else "-",
                        f"{100 * b.rate.low:.1f}-{100 * b.rate.high:.1f} %" if b.rate.n else "-",
                    )
                    for b in bins
                ),
                caption=f"Pass rate against {p.name} (nominal {_num(p.nominal)})",
            )
        )
    summary["pass_rate_by_parameter"] = by_param

    # --- worst cases ----------------------------------------------------------------------------------
    sev = analysis.severity(
        completed, [metric_values(c.metric) for c in spec.criteria], [(c.min, c.max) for c in spec.criteria]
    )
    worst = analysis.worst_cases(completed, sev, spec.worst) if n else np.zeros(0, dtype=np.intp)
    rerun_dir = directory.root / RERUN_DIR
    reruns: list[Path] = []
    worst_rows: list[dict[str, Any]] = []
    for i in worst:
        index = int(cols["index"][i])
        task_id = cols["task_id"][i]
        path = rerun_dir / f"{task_id}.toml"
        params = {p.name: cols[param_column(p.name)][i] for p in spec.parameters}
        header = [
            f"Task {index} ({task_id}) of sweep {spec.name}: the base campaign {spec.campaign_path.name}",
            f"on column {spec.column}, experiments {', '.join(spec.experiments)}, seed {cols['seed'][i]},",
            *(f"  {k} = {v!r}" for k, v in params.items()),
            f"Run it alone: {rerun_command(path)}",
        ]
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(tomlfile.dumps(spec.task_campaign(index), header=header))
        reruns.append(path)
        why = (
            cols["reason"][i]
            if cols["status"][i] != STATUS_COMPLETED
            else "; ".join(cols["failed_criteria"][i])
        )
        worst_rows.append(
            {
                "index": index,
                "task_id": task_id,
                "status": cols["status"][i],
                "why": why or "passed",
                "severity": float(sev[i]),
                "params": params,
                "metrics": {c.metric: float(metric_values(c.metric)[i]) for c in spec.criteria},
                "rerun": str(path),
                "command": rerun_command(path),
            }
        )
    summary["worst"] = worst_rows
    blocks.append(Heading(2, "Worst cases"))
    if worst_rows:
        blocks.append(
            Paragraph(
                "Tasks that did not complete first, then by the largest excess over a criterion's bound (in "
                "units of the bound). Each re-runs alone, with its campaign's full report, by the command "
                "below it."
            )
        )
        crit_metrics = [c.metric for c in spec.criteria]
        blocks.append(
            Table(
                ("task", "status", "why", *(p.name for p in spec.parameters), *crit_metrics),
                tuple(
                    (
                        f"{w['index']} ({w['task_id'][:8]})",
                        w["status"],
                        w["why"],
                        *(_num(w["params"][p.name]) for p in spec.parameters),
                        *(_num(w["metrics"][m]) for m in crit_metrics),
                    )
                    for w in worst_rows
                ),
            )
        )
        blocks.append(Bullets(tuple(f"task {w['index']}: `{w['command']}`" for w in worst_rows)))
    else:
        blocks.append(Paragraph("No rows yet."))

    # --- quantiles -----------------------------------------------------------------------------------
    quants = {m: analysis.quantiles(metric_values(m)[completed]) for m in metrics}
    summary["quantiles"] = {"at": list(analysis.QUANTILES), "metrics": quants}
    blocks.append(Heading(2, "Metric quantiles"))
    blocks.append(
        Table(
            (
                "metric",
                "tasks",
                "not finite",
                "min",
                *(f"q{int(100 * q):02d}" for q in analysis.QUANTILES),
                "max",
                "nominal",
            ),
            tuple(
                (
                    m,
                    str(q.n),
                    str(q.missing),
                    _num(q.min),
                    *(_num(v) for v in q.q),
                    _num(q.max),
                    _num(nominal_metrics.get(m)),
                )
                for m, q in quants.items()
            ),
            caption="Over the completed tasks (not finite: e.g. a step that never settles)",
        )
    )

    # --- figures -------------------------------------------------------------------------------------
    fig_dir = directory.root / FIGURES_DIR
    made: list[Path] = []
    axes = [figs.Axis(p.name, cols.get(param_column(p.name), []), p.nominal) for p in spec.parameters]
    limits = {c.metric: (c.min, c.max) for c in spec.criteria}
    pareto = pareto_metrics(spec, metrics)
    blocks.append(Heading(2, "Metrics against the parameters"))
    for m in _figure_metrics(spec, metrics, pareto) if n else []:
        name = "scatter_" + "".join(ch if ch.isalnum() else "_" for ch in m) + ".png"
        path = figs.metric_scatter(
            m,
            metric_values(m),
            axes,
            passed,
            fig_dir / name,
            nominal_y=nominal_metrics.get(m),
            limits=limits.get(m, (None, None)),
        )
        made.append(path)
        blocks.append(Image(str(path.relative_to(directory.root)), f"{m} against each varied parameter"))

    if pareto and n:
        objectives = np.column_stack([metric_values(m) for m in pareto])
        front = analysis.pareto_front(np.where(completed[:, None], objectives, np.nan))
        path = figs.pareto_figure(pareto, objectives, front, fig_dir / "pareto.png")
        made.append(path)
        summary["pareto"] = {
            "objectives": list(pareto),
            "front": [
                {
                    "index": int(cols["index"][i]),
                    "task_id": cols["task_id"][i],
                    "params": {p.name: cols[param_column(p.name)][i] for p in spec.parameters},
                    "objectives": dict(zip(pareto, (float(v) for v in objectives[i]), strict=True)),
                }
                for i in front
            ],
        }
        blocks.append(Heading(2, "Pareto front"))
        blocks.append(
            Paragraph(
                f"Tasks no other task beats in every one of {', '.join(pareto)} (all minimised), among the "
                f"completed tasks with every objective finite: {len(front)} of {int(completed.sum())}."
            )
        )
        blocks.append(
            Table(
                ("task", *(p.name for p in spec.parameters), *pareto),
                tuple(
                    (
                        str(cols["index"][i]),
                        *(_num(cols[param_column(p.name)][i]) for p in spec.parameters),
                        *(_num(float(v)) for v in objectives[i]),
                    )
                    for i in front
                ),
            )
        )
        blocks.append(
            Image(str(path.relative_to(directory.root)), "The design trade-off; circled: the front")
        )

    blocks.append(Heading(2, "Runs of the sweep"))
    blocks.append(
        Bullets(
            tuple(
                f"{s.get('started_at')} - {s.get('finished_at', 'interrupted')}: {s.get('executor')}, "
                f"{s.get('tasks_to_run')} tasks to run, {s.get('rows_written', '?')} rows written"
                for s in manifest.get("sessions", [])
            )
            or ("none",)
        )
    )
    md_path = directory.root / "report.md"
    html_path = directory.root / "report.html"
    summary_path = directory.root / "summary.json"
    md_path.write_text(render_markdown(blocks))
    html_path.write_text(render_html(blocks, f"Sweep {spec.name}"))
    summary_path.write_text(json.dumps(_clean(_as_data(summary)), indent=2, allow_nan=False) + "\n")
    return SweepReportFiles(md_path, html_path, summary_path, tuple(made), tuple(reruns))


def _as_data(value: Any) -> Any:
    """Dataclasses of :mod:`bench.sweep.analysis` as plain mappings."""
    import dataclasses

    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _as_data(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {k: _as_data(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_as_data(v) for v in value]
    return value
