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

from bench.experiments.catalog import KINDS
from bench.report.kinds import ReportContext
from bench.report.metrics import (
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


def _mean(values: Iterable[float]) -> float:
    vals = list(values)
    return float(np.mean(vals)) if vals and all(math.isfinite(v) for v in vals) else math.nan


def _step_dict(m: StepMetrics) -> dict[str, float]:
    return {f: getattr(m, f) for f in STEP_FIELDS}


def quantity_of(run: RunData) -> str:
    """The signal the run's kind controls ("position" or "force")."""
    return KINDS[run.kind].quantity


def step_of_run(run: RunData) -> StepMetrics:
    """The (single) step of a position_step / force_step run, from its recorded setpoint."""
    return multistep_metrics(run.time_s, run.signal(quantity_of(run)), run.setpoint)[0]


def reference_step(run: RunData, step: StepMetrics) -> tuple[dict[str, float] | None, str]:
    """The python-control simulation of ``step`` from the run's registers, or (None, why not)."""
    regs = run.registers
    if not regs:
        return None, "no register snapshot"
    deadzone = float(regs.get("PWM_DEADZONE", 0.0))
    if deadzone != 0.0:
        return None, f"PWM_DEADZONE = {deadzone:g}: the linear reference has no dead-zone compensation"
    quantity = quantity_of(run)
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
    m = step_metrics(resp.time_s, resp.output, t_step_s=0.0, initial=step.initial, reference=step.reference)
    return _step_dict(m), ""


def summarize_steps(runs: Sequence[RunData], experiment: str | None) -> dict[str, StepSummary]:
    """Table 1 or 2: per column, the mean figures of ``experiment``'s completed runs."""
    out: dict[str, StepSummary] = {}
    if experiment is None:
        return out
    for column in dict.fromkeys(r.column for r in runs if r.experiment == experiment and r.completed):
        chosen = [r for r in runs if r.experiment == experiment and r.column == column and r.completed]
        steps = [step_of_run(r) for r in chosen]
        values = {f: _mean(getattr(s, f) for s in steps) for f in STEP_FIELDS}
        summary = StepSummary(column, experiment, len(steps), values, steps=steps)
        if column == "simulation":
            refs = [reference_step(r, s) for r, s in zip(chosen, steps, strict=True)]
            good = [ref for ref, _ in refs if ref is not None]
            if good:
                summary.reference = {f: _mean(g[f] for g in good) for f in STEP_FIELDS}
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
    kind = KINDS.get(run.kind)
    if kind is None:
        out["error"] = f"unknown experiment kind {run.kind!r}: no report for it"
        return out
    try:
        out.update(kind.report.summarize(run, context))
    except MetricError as exc:
        out["error"] = str(exc)
    return out


def describe_run(run: RunData, summary: Mapping[str, Any]) -> str:
    """The runs table's line for one run, by its kind's report (the error, if its summary has one)."""
    if "error" in summary:
        return str(summary["error"])
    kind = KINDS.get(run.kind)
    return "" if kind is None else kind.report.describe(summary)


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
