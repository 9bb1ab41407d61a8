"""The report of a sweep directory, built from its rows (it can be rebuilt at any time, also mid-sweep):

report.md, report.html  why tasks did not pass (a valve calibration that failed told apart from a
                        controller that missed a criterion), the pass rate overall and against each varied
                        parameter, the worst cases beside the nominal point - every broken criterion with
                        its value - with the command that re-runs each as a single campaign, the parameters
                        ranked by their influence on each criterion that failed, metric quantiles, scatter
                        plots of the criteria's metrics against the parameters, and for a design sweep the
                        Pareto front of settling time, e_ss and control effort
summary.json            the same as data
figures/*.png
rerun/<task id>.toml    each worst case's campaign (parameters and seed written in), for campaign run

Every value is written in its engineering unit (:mod:`bench.sweep.units`): a pressure in kPa, a time in s,
``never`` for a step that never settled.
"""

from __future__ import annotations

import dataclasses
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
from bench.sweep.runner import manifest_builds, nominal_verdict
from bench.sweep.spec import Criterion, SweepSpec, run_label
from bench.sweep.store import read_rows
from bench.sweep.units import fmt, label

FIGURES_DIR = "figures"
RERUN_DIR = "rerun"
PARETO_DEFAULT_FIELDS: tuple[str, ...] = ("settling_s", "ess_pct", "effort_pwm_rms")
"""A design sweep's default trade-off: settling time against steady-state error and control effort, of the
first run that has all three."""
STEP_FIGURE_FIELDS: tuple[str, ...] = ("settling_s", "ess_pct")
"""Metrics drawn against the parameters when the sweep states no criteria."""
MAX_FIGURES = 12
NOMINAL = "nominal"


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


def broken(criterion: Criterion, value: Any) -> str:
    """A criterion that does not hold, with the value that breaks it: ``pstep.settling_s = 1.430 s
    (required <= 1.2 s)``."""
    return f"{criterion.metric} = {fmt(criterion.metric, value)} (required {_bound(criterion)})"


def _bound(criterion: Criterion) -> str:
    low, high = criterion.min, criterion.max
    if low is not None and high is not None:
        return f"within {fmt(criterion.metric, low)} .. {fmt(criterion.metric, high)}"
    if high is not None:
        return f"<= {fmt(criterion.metric, high)}"
    return f">= {fmt(criterion.metric, low)}"


@dataclass
class _Rows:
    """A sweep's rows as columns, in task order, and what every section reads of them."""

    spec: SweepSpec
    manifest: Mapping[str, Any]
    cols: dict[str, list[Any]]
    n: int
    metrics: list[str]

    @property
    def status(self) -> list[Any]:
        return self.cols.get("status", [])

    @property
    def completed(self) -> np.ndarray:
        return np.asarray([s == STATUS_COMPLETED for s in self.status], dtype=bool)

    @property
    def passed(self) -> np.ndarray:
        return np.asarray([bool(p) for p in self.cols.get("passed", [])], dtype=bool)

    @property
    def nominal(self) -> Mapping[str, Any]:
        return self.manifest.get("nominal", {})

    def values(self, metric: str) -> np.ndarray:
        raw = self.cols.get(metric_column(metric), [None] * self.n)
        return np.asarray([math.nan if v is None else v for v in raw], float)

    def params(self, i: int) -> dict[str, Any]:
        return {p.name: self.cols[param_column(p.name)][i] for p in self.spec.parameters}

    def causes(self) -> list[str]:
        column = next((c for c in self.spec.campaign.columns if c.name == self.spec.column), None)
        calibrates = bool(column is not None and column.calibrate_valves)
        c = self.cols
        return [
            analysis.failure_cause(
                c["status"][i],
                c.get("reason", [""] * self.n)[i] or "",
                bool(c["passed"][i]),
                c.get("failed_criteria", [[]] * self.n)[i] or [],
                int(c.get("run_attempts", [0] * self.n)[i] or 0),
                calibrates=calibrates,
            )
            for i in range(self.n)
        ]


def _read(directory: SweepDir) -> _Rows:
    spec = directory.load_spec()
    manifest = directory.manifest()
    table = read_rows(directory.root)
    raw = table.to_pydict() if table.num_rows else {}
    order = sorted(range(table.num_rows), key=lambda i: raw["index"][i])
    cols: dict[str, list[Any]] = {k: [v[i] for i in order] for k, v in raw.items()}
    listed: list[str] = list(manifest.get("metrics", []))
    metrics = [m for m in listed if metric_column(m) in cols] + sorted(
        c[len("metric.") :] for c in cols if c.startswith("metric.") and c[len("metric.") :] not in listed
    )
    return _Rows(spec, manifest, cols, len(order), metrics)


def build_sweep_report(directory: SweepDir) -> SweepReportFiles:
    """Analyse the rows of ``directory`` and write the report files (see the module docstring)."""
    rows = _read(directory)
    summary: dict[str, Any] = {}
    blocks: list[Block] = _header(rows, directory, summary)
    blocks += _causes_section(rows, summary)
    blocks += _pass_rates(rows, summary)
    worst_blocks, reruns = _worst_cases(rows, directory, summary)
    blocks += worst_blocks
    blocks += _influence(rows, summary)
    blocks += _quantiles(rows, summary)
    figure_blocks, made = _figures(rows, directory, summary)
    blocks += figure_blocks
    blocks += _sessions(rows)
    md_path = directory.root / "report.md"
    html_path = directory.root / "report.html"
    summary_path = directory.root / "summary.json"
    md_path.write_text(render_markdown(blocks))
    html_path.write_text(render_html(blocks, f"Sweep {rows.spec.name}"))
    summary_path.write_text(json.dumps(_clean(_as_data(summary)), indent=2, allow_nan=False) + "\n")
    return SweepReportFiles(md_path, html_path, summary_path, tuple(made), tuple(reruns))


# --- sections -------------------------------------------------------------------------------------------
def _header(rows: _Rows, directory: SweepDir, summary: dict[str, Any]) -> list[Block]:
    spec, manifest, n = rows.spec, rows.manifest, rows.n
    firmware, plant_impl = manifest_builds(manifest)
    warning = nominal_verdict(rows.nominal)
    budget = (
        ""
        if spec.max_tasks is None or spec.tasks == spec.points
        else f" (a budget of {spec.max_tasks} of the design's {spec.points} points, spread over it)"
    )
    blocks: list[Block] = [Heading(1, f"Sweep {spec.name}")]
    if warning is not None:
        title = "Warning: the nominal point fails the sweep's own criteria"
        blocks += [Heading(2, title), Paragraph(warning)]
    unfinished = "" if n == spec.tasks else f" (the sweep is not finished: sweep resume {directory.root})"
    blocks += [
        Paragraph(spec.description or "(no description)"),
        Bullets(
            (
                f"Sweep file: {manifest.get('source', spec.path)} (sha256 {spec.sha256})",
                f"Base campaign: {manifest.get('campaign_source', spec.campaign_path)}, column "
                f"'{spec.column}', experiments {', '.join(spec.experiments)}",
                f"Sampler: {spec.sampler}, seed {spec.seed}; {spec.tasks} tasks{budget}, {n} recorded"
                + unfinished,
                f"Code {manifest.get('code_version')}, firmware {manifest.get('firmware_version')} "
                f"({firmware} build), plant integrated by the {plant_impl} implementation",
                "Criteria: " + ("; ".join(_label(c) for c in spec.criteria) or "none (passed = completed)"),
            )
        ),
    ]
    summary.update(
        {
            "sweep": {
                "name": spec.name,
                "file": str(manifest.get("source", spec.path)),
                "sha256": spec.sha256,
            },
            "tasks": spec.tasks,
            "points": spec.points,
            "max_tasks": spec.max_tasks,
            "firmware": firmware,
            "plant_impl": plant_impl,
            "nominal_warning": warning,
            "recorded": n,
            "statuses": {s: int(sum(1 for x in rows.status if x == s)) for s in STATUSES},
            "criteria": [c.label for c in spec.criteria],
            "nominal": dict(rows.nominal),
        }
    )
    return blocks


def _label(criterion: Criterion) -> str:
    return f"{criterion.metric} {_bound(criterion)}"


def _causes_section(rows: _Rows, summary: dict[str, Any]) -> list[Block]:
    causes = rows.causes()
    counts = {c: causes.count(c) for c in analysis.CAUSES if c in causes}
    summary["causes"] = counts
    summary["cause_by_task"] = {int(rows.cols["index"][i]): c for i, c in enumerate(causes)}
    if not rows.n:
        return []
    text = (
        "Each task either passed, or did not for one of these reasons. A valve calibration that failed "
        "stopped its task before any run (the design was never tried); a controller that missed a "
        "criterion ran every run to the end."
    )
    table = Table(("outcome", "tasks", "share"), tuple(
        (cause, str(k), f"{100 * k / rows.n:.1f} %") for cause, k in counts.items()
    ), caption="What became of the tasks")  # fmt: skip
    return [Heading(2, "Outcomes"), Paragraph(text), table]


def _pass_rates(rows: _Rows, summary: dict[str, Any]) -> list[Block]:
    passed, nominal = rows.passed, rows.nominal
    overall = analysis.pass_rate(passed)
    summary["pass_rate"] = overall
    statuses = summary["statuses"]
    nominal_metrics: Mapping[str, Any] = nominal.get("metrics", {})
    said = [broken(c, nominal_metrics.get(c.metric)) for c in rows.spec.criteria
            if not c.holds(nominal_metrics.get(c.metric))]  # fmt: skip
    said += [f for f in nominal.get("failed_criteria", []) if ": no fault" in f]
    nominal_text = "passed" if nominal.get("passed") else f"not passed ({'; '.join(said)})"
    blocks: list[Block] = [
        Heading(2, "Pass rate"),
        Paragraph(
            f"Passed: {_rate_text(overall)} of the recorded tasks. Completed {int(rows.completed.sum())}, "
            + ", ".join(f"{s} {statuses[s]}" for s in STATUSES if s != STATUS_COMPLETED)
            + f". A task that did not complete has not passed. Nominal (the base campaign unvaried): "
            f"{nominal_text}."
        ),
    ]
    by_param: dict[str, list[analysis.Bin]] = {}
    for p in rows.spec.parameters:
        values = rows.cols.get(param_column(p.name), [])
        if not values:
            continue
        bins = analysis.pass_rate_by(values, passed)
        by_param[p.name] = bins
        blocks.append(
            Table(
                (label(p.name), "tasks", "passed", "pass rate", "95 % interval"),
                tuple(
                    (
                        _bin(p.name, b),
                        str(b.rate.n),
                        str(b.rate.passed),
                        f"{100 * b.rate.rate:.1f} %" if b.rate.n else "-",
                        f"{100 * b.rate.low:.1f}-{100 * b.rate.high:.1f} %" if b.rate.n else "-",
                    )
                    for b in bins
                ),
                caption=f"Pass rate against {p.name} (nominal {fmt(p.name, p.nominal)})",
            )
        )
    summary["pass_rate_by_parameter"] = by_param
    return blocks


def _bin(name: str, b: analysis.Bin) -> str:
    """A bin's range in the parameter's unit (the last bin includes its upper edge)."""
    if b.low == b.high or not isinstance(b.low, int | float):
        return fmt(name, b.low, with_unit=False)
    closing = "]" if b.label.endswith("]") else ")"
    return f"[{fmt(name, b.low, with_unit=False)}, {fmt(name, b.high, with_unit=False)}{closing}"


def _worst_cases(rows: _Rows, directory: SweepDir, summary: dict[str, Any]) -> tuple[list[Block], list[Path]]:
    spec, cols = rows.spec, rows.cols
    criteria_values = [rows.values(c.metric) for c in spec.criteria]
    sev = analysis.severity(rows.completed, criteria_values, [(c.min, c.max) for c in spec.criteria])
    worst = analysis.worst_cases(rows.completed, sev, spec.worst) if rows.n else np.zeros(0, dtype=np.intp)
    causes = rows.causes()
    reruns: list[Path] = []
    worst_rows: list[dict[str, Any]] = []
    for i in worst:
        path = _write_rerun(rows, directory, int(i))
        reruns.append(path)
        metrics = {c.metric: float(v[i]) for c, v in zip(spec.criteria, criteria_values, strict=True)}
        worst_rows.append(
            {
                "index": int(cols["index"][i]),
                "task_id": cols["task_id"][i],
                "status": cols["status"][i],
                "cause": causes[i],
                "why": _why(rows, int(i), metrics) or "passed",
                "broken": [
                    broken(c, metrics[c.metric])
                    for c in spec.criteria
                    if cols["status"][i] == STATUS_COMPLETED and not c.holds(metrics[c.metric])
                ],
                "severity": float(sev[i]),
                "params": rows.params(int(i)),
                "metrics": metrics,
                "rerun": str(path),
                "command": rerun_command(path),
            }
        )
    summary["worst"] = worst_rows
    blocks: list[Block] = [Heading(2, "Worst cases")]
    if not worst_rows:
        return [*blocks, Paragraph("No rows yet.")], reruns
    blocks.append(
        Paragraph(
            "Tasks that did not complete first, then by the largest excess over a criterion's bound (in "
            "units of the bound), beside the nominal point (the base campaign unvaried). Each re-runs "
            "alone, with its campaign's full report, by the command below the table."
        )
    )
    blocks.append(_worst_table(rows, worst_rows))
    blocks.append(Bullets(tuple(f"task {w['index']}: {w['why']}" for w in worst_rows)))
    blocks.append(Bullets(tuple(f"task {w['index']}: `{w['command']}`" for w in worst_rows)))
    return blocks, reruns


def _why(rows: _Rows, i: int, metrics: Mapping[str, float]) -> str:
    """Why a task did not pass: its failure's reason, or each broken criterion with its value."""
    cols = rows.cols
    if cols["status"][i] != STATUS_COMPLETED:
        return str(cols["reason"][i])
    said = [broken(c, metrics[c.metric]) for c in rows.spec.criteria if not c.holds(metrics[c.metric])]
    said += [f for f in cols["failed_criteria"][i] if ": no fault" in f]
    return "; ".join(said)


def _worst_table(rows: _Rows, worst: Sequence[Mapping[str, Any]]) -> Table:
    """One column per task, the nominal point first, one row per parameter and criterion: as many columns
    as worst cases, so the table stays within the page whatever the parameters."""
    spec, nominal = rows.spec, rows.nominal
    nominal_metrics: Mapping[str, Any] = nominal.get("metrics", {})
    heads = (NOMINAL, *(f"task {w['index']}" for w in worst))
    body: list[tuple[str, ...]] = [
        ("outcome", "passed" if nominal.get("passed") else "not passed", *(w["cause"] for w in worst)),
    ]
    for p in spec.parameters:
        body.append((label(p.name), fmt(p.name, p.nominal, with_unit=False),
                     *(fmt(p.name, w["params"][p.name], with_unit=False) for w in worst)))  # fmt: skip
    for c in spec.criteria:
        cells = []
        for value in (nominal_metrics.get(c.metric), *(w["metrics"][c.metric] for w in worst)):
            cells.append(fmt(c.metric, value, with_unit=False) + ("" if c.holds(value) else " (MISS)"))
        body.append((f"{label(c.metric)} {_bound(c)}", *cells))
    return Table(("", *heads), tuple(body), caption="The worst cases beside the nominal point")


def _write_rerun(rows: _Rows, directory: SweepDir, i: int) -> Path:
    spec, cols = rows.spec, rows.cols
    index, task_id = int(cols["index"][i]), cols["task_id"][i]
    path = directory.root / RERUN_DIR / f"{task_id}.toml"
    header = [
        f"Task {index} ({task_id}) of sweep {spec.name}: the base campaign {spec.campaign_path.name}",
        f"on column {spec.column}, experiments {', '.join(spec.experiments)}, seed {cols['seed'][i]},",
        *(f"  {k} = {v!r}" for k, v in rows.params(i).items()),
        f"Run it alone: {rerun_command(path)}",
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(tomlfile.dumps(spec.task_campaign(index), header=header))
    return path


def _influence(rows: _Rows, summary: dict[str, Any]) -> list[Block]:
    """Every criterion that some completed task missed: the varied parameters ranked by how much they move
    its outcome over the completed tasks (:func:`bench.sweep.analysis.influence`)."""
    done = rows.completed
    params = {p.name: [v for v, d in zip(rows.cols.get(param_column(p.name), []), done, strict=True) if d]
              for p in rows.spec.parameters}  # fmt: skip
    summary["influence"] = {}
    blocks: list[Block] = []
    for c in rows.spec.criteria:
        values = rows.values(c.metric)[done]
        missed = np.asarray([not c.holds(float(v)) for v in values], dtype=bool)
        if not missed.any() or not params:
            continue
        ranked = analysis.influence(params, missed, values)
        summary["influence"][c.metric] = ranked
        caption = f"{c.metric} {_bound(c)}: missed by {int(missed.sum())} of {missed.size} completed tasks"
        if missed.all():
            blocks.append(Paragraph(f"{caption}, everywhere: no varied parameter frees it within its range."))
            continue
        rho = "rank correlation with the metric"
        table = Table(
            ("parameter", "miss-rate spread", "missed most at", "missed least at", rho),
            tuple(
                (
                    label(f.parameter),
                    f"{100 * f.spread:.0f} %",
                    f"{_bin(f.parameter, f.worst_bin)}: {_share(f.worst_bin.rate)}",
                    f"{_bin(f.parameter, f.best_bin)}: {_share(f.best_bin.rate)}",
                    f"{f.rho:+.2f}" if math.isfinite(f.rho) else "-",
                )
                for f in ranked
            ),
            caption=caption,
        )
        blocks.append(table)
    if not blocks:
        return []
    text = (
        "For each criterion some completed task missed, the varied parameters ranked by influence: how far "
        "its miss rate moves across a parameter's range (its pass-rate bins), then how strongly its metric "
        "follows the parameter (Spearman's rank correlation; + the metric grows with the parameter). Tasks "
        "that did not complete are left out: they say nothing about a criterion."
    )
    return [Heading(2, "Which parameters matter"), Paragraph(text), *blocks]


def _share(rate: analysis.Rate) -> str:
    return f"{rate.passed}/{rate.n} missed"


def _quantiles(rows: _Rows, summary: dict[str, Any]) -> list[Block]:
    completed = rows.completed
    quants = {m: analysis.quantiles(rows.values(m)[completed]) for m in rows.metrics}
    summary["quantiles"] = {"at": list(analysis.QUANTILES), "metrics": quants}
    nominal_metrics: Mapping[str, Any] = rows.nominal.get("metrics", {})
    heads = ("metric", "tasks", "no value", "min", *(f"q{int(100 * q):02d}" for q in analysis.QUANTILES))
    body = tuple(
        (
            label(m),
            str(q.n),
            str(q.missing),
            *(fmt(m, v, with_unit=False) for v in (q.min, *q.q, q.max, nominal_metrics.get(m))),
        )
        for m, q in quants.items()
    )
    caption = "Over the completed tasks; no value: the event never happened (a step that never settles)"
    return [Heading(2, "Metric quantiles"), Table((*heads, "max", NOMINAL), body, caption=caption)]


def _figures(rows: _Rows, directory: SweepDir, summary: dict[str, Any]) -> tuple[list[Block], list[Path]]:
    from bench.sweep import figures as figs

    spec, cols, n = rows.spec, rows.cols, rows.n
    fig_dir = directory.root / FIGURES_DIR
    made: list[Path] = []
    axes = [figs.Axis(p.name, cols.get(param_column(p.name), []), p.nominal) for p in spec.parameters]
    limits = {c.metric: (c.min, c.max) for c in spec.criteria}
    nominal_metrics: Mapping[str, Any] = rows.nominal.get("metrics", {})
    pareto = pareto_metrics(spec, rows.metrics)
    blocks: list[Block] = [Heading(2, "Metrics against the parameters")]
    for m in _figure_metrics(spec, rows.metrics, pareto) if n else []:
        name = "scatter_" + "".join(ch if ch.isalnum() else "_" for ch in m) + ".png"
        path = figs.metric_scatter(
            m,
            rows.values(m),
            axes,
            rows.passed,
            fig_dir / name,
            nominal_y=nominal_metrics.get(m),
            limits=limits.get(m, (None, None)),
        )
        made.append(path)
        blocks.append(Image(str(path.relative_to(directory.root)), f"{m} against each varied parameter"))
    if pareto and n:
        more, path = _pareto(rows, pareto, fig_dir, summary)
        made.append(path)
        blocks += more
        blocks.append(
            Image(str(path.relative_to(directory.root)), "The design trade-off; circled: the front")
        )
    return blocks, made


def _pareto(
    rows: _Rows, pareto: Sequence[str], fig_dir: Path, summary: dict[str, Any]
) -> tuple[list[Block], Path]:
    from bench.sweep import figures as figs

    spec, cols, completed = rows.spec, rows.cols, rows.completed
    objectives = np.column_stack([rows.values(m) for m in pareto])
    front = analysis.pareto_front(np.where(completed[:, None], objectives, np.nan))
    path = figs.pareto_figure(pareto, objectives, front, fig_dir / "pareto.png")
    summary["pareto"] = {
        "objectives": list(pareto),
        "front": [
            {
                "index": int(cols["index"][i]),
                "task_id": cols["task_id"][i],
                "params": rows.params(int(i)),
                "objectives": dict(zip(pareto, (float(v) for v in objectives[i]), strict=True)),
            }
            for i in front
        ],
    }
    text = (
        f"Tasks no other task beats in every one of {', '.join(pareto)} (all minimised), among the completed "
        f"tasks with every objective finite: {len(front)} of {int(completed.sum())}."
    )
    table = Table(
        ("task", *(label(p.name) for p in spec.parameters), *(label(m) for m in pareto)),
        tuple(
            (
                str(cols["index"][i]),
                *(fmt(p.name, cols[param_column(p.name)][i], with_unit=False) for p in spec.parameters),
                *(fmt(m, float(v), with_unit=False) for m, v in zip(pareto, objectives[i], strict=True)),
            )
            for i in front
        ),
    )
    return [Heading(2, "Pareto front"), Paragraph(text), table], path


def _sessions(rows: _Rows) -> list[Block]:
    return [
        Heading(2, "Runs of the sweep"),
        Bullets(
            tuple(
                f"{s.get('started_at')} - {s.get('finished_at', 'interrupted')}: {s.get('executor')}, "
                f"{s.get('tasks_to_run')} tasks to run, {s.get('rows_written', '?')} rows written"
                for s in rows.manifest.get("sessions", [])
            )
            or ("none",)
        ),
    ]


def _as_data(value: Any) -> Any:
    """Dataclasses of :mod:`bench.sweep.analysis` as plain mappings."""

    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _as_data(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, Mapping):
        return {k: _as_data(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_as_data(v) for v in value]
    return value
