"""From recorded runs to the paper's tables: metrics per run, means over repeats.

Pure functions on :class:`bench.report.runs.RunData` (no I/O). Table 1 is the position step, Table 2 the
force step (each: the campaign's chosen experiment, per column, mean over its repeats), Table 3 the
deflection under the mass per ks, read from the samples. Beside the simulation column stands the
independent python-control simulation of the same step (:mod:`bench.report.reference`) from the registers
the run started with. The sweeps are :mod:`bench.report.sweeps`, the verdicts :mod:`bench.report.scorecard`.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bench.report.kinds import KindCatalogue, ReportContext
from bench.report.limits import StrokeReading, stroke_reading
from bench.report.metrics import (
    SENSOR_STEP,
    DeflectionMetrics,
    MetricError,
    StepMetrics,
    deflection_metrics,
    multistep_metrics,
    step_metrics,
)
from bench.report.paper_data import TABLE3_GRAVITY_M_S2
from bench.report.reference import (
    bank_from_registers,
    equilibrium_output,
    law_from_register,
    quantize_force_n,
    quantize_position_mm,
    simulate_step,
)
from bench.report.runs import RunData
from protocol.constants import TICK_PERIOD_S

STEP_FIELDS: tuple[str, ...] = ("rise_s", "settling_s", "overshoot_pct", "ess_pct", "rms_error")
"""The step figures averaged over repeats and reported."""


@dataclass
class StepSummary:
    """One table column: the mean step figures over the repeats, and the reference simulation's."""

    column: str
    experiment: str
    repeats: int
    values: dict[str, float]
    reference: dict[str, float] | None = None
    """The python-control simulation of the same step (None where it does not apply)."""
    reference_note: str = ""
    steps: list[StepMetrics] = field(default_factory=list)
    strokes: list[StrokeReading] = field(default_factory=list)
    """Where the rod went in each run read (completed or not)."""
    failed: list[str] = field(default_factory=list)
    """The runs of this column that did not complete, each with its status and error."""

    @property
    def invalid(self) -> str:
        """Why this column's figures of the step cannot stand ("" when they can): a run that reached an end
        stop or left the soft limits, or one that did not complete."""
        reasons = [s.reason() for s in self.strokes if not s.ok]
        return "; ".join([*reasons, *self.failed])


@dataclass
class DeflectionRow:
    """One Table 3 row of one column: ks, theory m g / ks, and the deflection read from the samples (the
    peak and at fixed delays after the mass event); the fitted static deflection is an extra, with its
    residual, never the reading compared."""

    ks_n_per_mm: float
    mass_kg: float
    theory_mm: float
    peak_mm: float
    peak_time_s: float
    at_delay_mm: dict[float, float]
    repeats: int
    column: str = "experiment"
    static_mm: float = math.nan
    static_residual_mm: float = math.nan
    invalid: str = ""
    """Why the row cannot stand although measured (a run reached an end stop, left the soft limits)."""


TIMING_FIELDS: tuple[str, ...] = ("rise_s", "settling_s")
"""Figures that are NaN when the step never got there (StepMetrics): the report reads those as never."""


def _mean(values: Iterable[float]) -> float:
    vals = list(values)
    return float(np.mean(vals)) if vals and all(math.isfinite(v) for v in vals) else math.nan


def _mean_timing(values: Iterable[float]) -> float:
    """The mean of a rise or settling time over repeats; +inf (never) when any repeat never got there."""
    vals = list(values)
    if not vals:
        return math.nan
    return math.inf if any(not math.isfinite(v) for v in vals) else float(np.mean(vals))


def _mean_step(steps: Sequence[StepMetrics]) -> dict[str, float]:
    return {
        f: (_mean_timing if f in TIMING_FIELDS else _mean)(getattr(s, f) for s in steps) for f in STEP_FIELDS
    }


def run_stroke(run: RunData) -> StrokeReading:
    """The end stops and soft limits of ``run``'s record (bench.report.limits)."""
    return stroke_reading(run.time_s, run.position_mm, run.registers, run.faults)


def not_completed(run: RunData) -> str:
    """A run that did not complete, in words ("" when it did)."""
    if run.completed:
        return ""
    return f"run {run.key} {run.status}" + (f": {run.error}" if run.error else "")


def _step_dict(m: StepMetrics) -> dict[str, float]:
    return {f: getattr(m, f) for f in STEP_FIELDS}


def quantity_of(run: RunData, kinds: KindCatalogue) -> str:
    """The signal the run's kind controls ("position" or "force")."""
    return kinds[run.kind].quantity


def step_of_run(run: RunData, quantity: str) -> StepMetrics:
    """The (single) step of a position_step / force_step run (of ``quantity``), from its setpoint."""
    floor = SENSOR_STEP[quantity]
    return multistep_metrics(run.time_s, run.signal(quantity), run.setpoint, settling_floor=floor)[0]


def reference_step(run: RunData, step: StepMetrics, quantity: str) -> tuple[dict[str, float] | None, str]:
    """The python-control simulation of ``step`` (of ``quantity``) from the run's registers, or (None, why
    not)."""
    regs = run.registers
    if not regs:
        return None, "no register snapshot"
    deadzone = float(regs.get("PWM_DEADZONE", 0.0))
    if deadzone != 0.0:
        return None, f"PWM_DEADZONE = {deadzone:g}: the linear reference has no dead-zone compensation"
    bank = bank_from_registers(regs, quantity)
    # the simulation starts at rest where the record was just before the step: the last sample's output
    # and PWM (the loop should have settled there: the campaign's settle_s and pre_s see to that)
    last = int(np.searchsorted(run.time_s, step.t_step_s)) - 1
    if last < 0:
        return None, "no sample before the step"
    u0 = float(run.pwm[last])
    measured = float(run.signal(quantity)[last])
    duration = float(run.time_s[-1] - step.t_step_s)
    quantize = quantize_position_mm if quantity == "position" else quantize_force_n
    # the plant's true output then: the model's rest output under u0 when the model has one and the sensor
    # reads it as what was measured (the sensor's resolution hides the difference), else the measured value
    rest = equilibrium_output(bank, u0)
    true_initial = measured
    if rest is not None and quantize(rest) == quantize(measured):
        true_initial = rest
    resp = simulate_step(
        bank,
        law_from_register(regs.get("CONTROL_LAW", 1)),
        ts_s=TICK_PERIOD_S,
        initial=true_initial,
        reference=step.reference,
        duration_s=duration,
        u0=u0,
        pwm_limit=float(regs.get("PWM_LIMIT", 255)),
        quantize=quantize,
    )
    m = step_metrics(
        resp.time_s,
        resp.output,
        t_step_s=0.0,
        initial=step.initial,
        reference=step.reference,
        settling_floor=SENSOR_STEP[quantity],
    )
    return _step_dict(m), ""


def summarize_steps(
    runs: Sequence[RunData], experiment: str | None, kinds: KindCatalogue
) -> dict[str, StepSummary]:
    """Table 1 or 2: per column, the mean figures of ``experiment``'s completed runs (never, +inf, for a
    timing that some repeat never reached), where the rod went in every run, and the runs that failed."""
    out: dict[str, StepSummary] = {}
    if experiment is None:
        return out
    for column in dict.fromkeys(r.column for r in runs if r.experiment == experiment):
        mine = [r for r in runs if r.experiment == experiment and r.column == column]
        chosen: list[RunData] = []
        steps: list[StepMetrics] = []
        failed = [not_completed(r) for r in mine if not r.completed]
        for r in mine:
            if not r.completed:
                continue
            try:
                steps.append(step_of_run(r, quantity_of(r, kinds)))
            except MetricError as exc:
                failed.append(f"run {r.key}: {exc}")
                continue
            chosen.append(r)
        summary = StepSummary(column, experiment, len(steps), _mean_step(steps), steps=steps)
        summary.strokes = [run_stroke(r) for r in mine if r.time_s.size]
        summary.failed = failed
        if column == "simulation":
            refs = [reference_step(r, s, quantity_of(r, kinds)) for r, s in zip(chosen, steps, strict=True)]
            good = [ref for ref, _ in refs if ref is not None]
            if good:
                summary.reference = {
                    f: (_mean_timing if f in TIMING_FIELDS else _mean)(g[f] for g in good)
                    for f in STEP_FIELDS
                }
            else:
                summary.reference_note = refs[0][1] if refs else ""
        out[column] = summary
    return out


def deflection_of_run(run: RunData, delays_s: tuple[float, ...]) -> DeflectionMetrics:
    """Deflection metrics of a compliance_mass run between its "mass on" and "mass off" events."""
    on = run.event_time("mass on")
    off = run.event_time("mass off")
    if on is None:
        raise MetricError(f"run {run.key} has no executed 'mass on' event")
    end = off if off is not None else float(run.time_s[-1])
    ki = float(run.params.get("ki", 0.0))
    tau = float(run.params["ks_n_per_mm"]) / ki if ki > 0.0 else None
    return deflection_metrics(
        run.time_s, run.position_mm, t_event_s=on, t_end_s=end, delays_s=delays_s, decay_tau_s=tau
    )


def table3_rows(
    runs: Sequence[RunData], experiment: str | None, delays_s: tuple[float, ...], column: str = "experiment"
) -> list[DeflectionRow]:
    """Table 3 of ``column``: per ks (ascending), the mean deflection of ``experiment``'s completed runs."""
    if experiment is None:
        return []
    chosen = [r for r in runs if r.experiment == experiment and r.completed and r.column == column]
    by_ks: dict[float, list[tuple[RunData, DeflectionMetrics]]] = {}
    for r in chosen:
        try:
            metrics = deflection_of_run(r, delays_s)
        except MetricError:  # the runs table shows why; Table 3 reads the runs that can be read
            continue
        by_ks.setdefault(float(r.params["ks_n_per_mm"]), []).append((r, metrics))
    rows = []
    for ks in sorted(by_ks):
        items = by_ks[ks]
        mass = float(items[0][0].params["mass_kg"])
        rows.append(
            DeflectionRow(
                ks_n_per_mm=ks,
                mass_kg=mass,
                theory_mm=mass * TABLE3_GRAVITY_M_S2 / ks,
                peak_mm=_mean(d.peak_mm for _, d in items),
                peak_time_s=_mean(d.peak_time_s for _, d in items),
                at_delay_mm={t: _mean(d.at_delay_mm[t] for _, d in items) for t in delays_s},
                repeats=len(items),
                column=column,
                static_mm=_mean(d.static_mm for _, d in items),
                static_residual_mm=_mean(d.static_residual_mm for _, d in items),
                invalid="; ".join(
                    f"{r.key} {stroke.reason()}" for r, _ in items if not (stroke := run_stroke(r)).ok
                ),
            )
        )
    return rows


def run_summary(run: RunData, context: ReportContext) -> dict[str, Any]:
    """The figures of any one run as plain data for ``summary.json``: what every run has, then what its
    kind's report summarises (``ExperimentKind.report``)."""
    out: dict[str, Any] = {
        "column": run.column,
        "experiment": run.experiment,
        "kind": run.kind,
        "variant": run.variant,
        "repeat": run.repeat,
        "status": run.status,
        "samples": int(run.time_s.size),
        "lost_samples": run.lost_samples,
        "db": str(run.db_path),
    }
    if not run.completed or run.time_s.size == 0:
        return out
    kind = context.kinds.get(run.kind)
    if kind is None:
        out["error"] = f"unknown experiment kind {run.kind!r}: no report for it"
        return out
    try:
        out.update(kind.report.summarize(run, context))
    except MetricError as exc:
        out["error"] = str(exc)
    return out


def describe_run(run: RunData, summary: Mapping[str, Any], kinds: KindCatalogue) -> str:
    """The runs table's line for one run, by its kind's report (the error, if its summary has one)."""
    stroke = (summary.get("stroke") or {}).get("reason") or ""
    if "error" in summary:
        return "; ".join(p for p in (str(summary["error"]), stroke) if p)
    kind = kinds.get(run.kind)
    said = "" if kind is None else kind.report.describe(summary)
    return "; ".join(p for p in (said, f"FAIL: {stroke}" if stroke else "") if p)


def ess_by_experiment(
    runs: Sequence[RunData], summaries: Mapping[str, Mapping[str, Any]], column: str
) -> dict[str, list[tuple[str, float]]]:
    """The steady-state error of every step of every stepping run in ``column``, by experiment (file order):
    (label, e_ss %) with the label naming the run's variant and the step's target."""
    out: dict[str, list[tuple[str, float]]] = {}
    for run in runs:
        if run.column != column or not run.completed:
            continue
        steps = summaries.get(run.key, {}).get("steps")
        if not steps:
            continue
        entries = out.setdefault(run.experiment, [])
        for i, step in enumerate(steps):
            where = f"{run.variant}, " if run.variant else ""
            value = step.get("ess_pct")
            entries.append(
                (
                    f"{where}step {i + 1} to {step['reference']:g}",
                    float(value) if value is not None else math.nan,
                )
            )
    return out


@dataclass(frozen=True)
class LevelsSummary:
    """Every level of a multistep experiment in one column: its steady-state errors, and why they cannot
    stand when a run reached an end stop, left the soft limits or did not complete."""

    experiment: str
    column: str
    labels: tuple[str, ...]
    ess_pct: tuple[float, ...]
    invalid: str = ""


def summarize_levels(
    runs: Sequence[RunData],
    summaries: Mapping[str, Mapping[str, Any]],
    experiment: str | None,
    column: str = "experiment",
) -> LevelsSummary | None:
    """The levels of ``experiment``'s runs in ``column`` (None when the campaign has no such runs)."""
    mine = [r for r in runs if experiment is not None and r.experiment == experiment and r.column == column]
    if not mine:
        return None
    entries = ess_by_experiment(mine, summaries, column).get(str(experiment), [])
    reasons = [f"{r.key} {s.reason()}" for r in mine if r.time_s.size and not (s := run_stroke(r)).ok]
    reasons += [not_completed(r) for r in mine if not r.completed]
    return LevelsSummary(
        str(experiment),
        column,
        tuple(label for label, _ in entries),
        tuple(value for _, value in entries),
        "; ".join(reasons),
    )
