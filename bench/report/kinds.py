"""How the campaign report shows an experiment kind: the building blocks a kind picks its report from.

An :class:`bench.experiments.kind.ExperimentKind` carries a :class:`KindReport`: what one of its runs
summarises to in ``summary.json``, the line that describes such a run in the report's runs table, and the
figures an experiment of the kind draws. The report iterates the catalogue of kinds and asks each; it knows
no kind by name. The factories below build the reports of the paper's kinds; a new kind may use them or
write its own three functions.

Nothing here imports numpy or matplotlib at import time (the kind modules import this one, and the command
line must start fast): the returned functions import what they need when a report is built.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from bench.report.paper_data import TABLE3_GRAVITY_M_S2

if TYPE_CHECKING:
    from bench.report.analysis import DeflectionRow
    from bench.report.runs import RunData

Figure = tuple[Path, str]
"""A written PNG and its caption."""


class ReportedKind(Protocol):
    """What the report needs of an experiment kind (``bench.experiments.kind.ExperimentKind`` has it)."""

    @property
    def quantity(self) -> str:
        """The signal the kind controls: "position" or "force"."""

    @property
    def report(self) -> KindReport:
        """How its runs are summarised, described and drawn."""


KindCatalogue = Mapping[str, ReportedKind]
"""Kind name -> kind. The caller hands the report its catalogue (``bench.experiments.kinds.KINDS``), so
the report never imports the experiments: layers point down only (docs/architecture.md)."""


@dataclass(frozen=True)
class ReportContext:
    """What the report knows beyond one run: the campaign's report settings and its tables."""

    deflection_delays_s: tuple[float, ...] = ()
    table3: Sequence[DeflectionRow] = field(default_factory=tuple)
    """Table 3's rows (the compliance-with-mass figure draws them)."""
    table3_experiment: str | None = None
    paper_steps: Mapping[str, Mapping[str, Mapping[str, float]]] = field(default_factory=dict)
    """Experiment -> the paper's table its step figures are marked with (Table 1 or 2: column -> figure)."""
    kinds: KindCatalogue = field(default_factory=dict)
    """The experiment kinds the runs may be of (a run of a kind not here is reported as unknown)."""


Summarize = Callable[["RunData", ReportContext], dict[str, Any]]
"""The figures of one completed run for ``summary.json`` (may raise ``MetricError``)."""
Describe = Callable[[Mapping[str, Any]], str]
"""One line for the runs table, from that summary."""
DrawFigures = Callable[[Sequence["RunData"], str, Path, ReportContext], list[Figure]]
"""The figures of one experiment (all its runs, both columns), written into the folder given."""


@dataclass(frozen=True)
class KindReport:
    """The three things the report asks of a kind."""

    summarize: Summarize
    describe: Describe
    figures: DrawFigures


def _no_figures(runs: Sequence[RunData], experiment: str, out: Path, context: ReportContext) -> list[Figure]:
    return []


# --- the signal a kind controls: steps and their metrics ------------------------------------------------


def _steps_summary(quantity: str) -> Summarize:
    def summarize(run: RunData, context: ReportContext) -> dict[str, Any]:
        from bench.report.metrics import SENSOR_STEP, multistep_metrics, rms_error

        floor = SENSOR_STEP[quantity]
        steps = multistep_metrics(run.time_s, run.signal(quantity), run.setpoint, settling_floor=floor)
        return {
            "steps": [s.as_dict() for s in steps],
            "rms_error": rms_error(run.signal(quantity), run.setpoint),
        }

    return summarize


def _timing(value: float | None) -> str:
    """A rise or settling time for a runs-table line: a step that never reached 90 % or never settled
    has NaN (None once in JSON) there (bench.report.metrics), which reads as never."""
    from bench.report.tables import fmt

    if value is None or value != value:
        return "never"
    return fmt(value, "s")


def _describe_steps(summary: Mapping[str, Any]) -> str:

    steps = summary.get("steps")
    if not steps:
        return ""
    first = steps[0]
    rise, settling = (_timing(first[f]) for f in ("rise_s", "settling_s"))
    return f"{len(steps)} step(s); first: rise {rise}, settling {settling}"


FigureSpec = Callable[[Sequence["RunData"], str, str, Path, ReportContext], "Figure | None"]
"""One figure of a steps kind: (runs, experiment, quantity, folder, context) -> figure or None."""


def overlay(title: str, filename: str, caption: str) -> FigureSpec:
    """Every column of the experiment on one pair of axes (response with setpoint, control signal), the
    paper's settling times marked when the experiment fills Table 1 or 2."""

    def draw(
        runs: Sequence[RunData], experiment: str, quantity: str, out: Path, context: ReportContext
    ) -> Figure | None:
        from bench.report import figures

        paper = context.paper_steps.get(experiment)
        path = figures.response_overlay(runs, experiment, quantity, title, out / filename, paper)
        return None if path is None else (path, caption)

    return draw


def side_by_side(title: str, filename: str, caption: str) -> FigureSpec:
    """One panel pair per column, side by side on shared scales."""

    def draw(
        runs: Sequence[RunData], experiment: str, quantity: str, out: Path, context: ReportContext
    ) -> Figure | None:
        from bench.report import figures

        path = figures.response_columns(runs, experiment, quantity, title, out / filename)
        return None if path is None else (path, caption)

    return draw


def normalized_overlay(title: str, filename: str, caption: str) -> FigureSpec:
    """Every run of a sweep of steps, each as the fraction of its step covered, against the time since it,
    one panel per direction with every column on it (so steps of any size and direction compare at a
    glance), the paper's settling times marked when the sweep fills Table 1 or 2."""

    def draw(
        runs: Sequence[RunData], experiment: str, quantity: str, out: Path, context: ReportContext
    ) -> Figure | None:
        from bench.report import figures
        from bench.report.sweeps import direction_name

        paper = context.paper_steps.get(experiment)
        names = {d: direction_name(quantity, d) for d in (1, -1)}
        path = figures.normalized_steps(runs, experiment, quantity, title, out / filename, paper, names)
        return None if path is None else (path, caption)

    return draw


def steps_report(quantity: str, *specs: FigureSpec) -> KindReport:
    """A kind that steps the setpoint of ``quantity`` ("position" or "force"): every step's metrics."""

    def draw(runs: Sequence[RunData], experiment: str, out: Path, context: ReportContext) -> list[Figure]:
        made = (spec(runs, experiment, quantity, out, context) for spec in specs)
        return [figure for figure in made if figure is not None]

    return KindReport(_steps_summary(quantity), _describe_steps, draw)


# --- compliance -------------------------------------------------------------------------------------------


def _compliance_summary(run: RunData, context: ReportContext) -> dict[str, Any]:
    import numpy as np

    from bench.report.metrics import SENSOR_STEP, STEADY_WINDOW_S, step_metrics

    out: dict[str, Any] = {}
    t_on = run.event_time("target step")
    if t_on is not None:
        before = run.position_mm[(run.time_s < t_on) & (run.time_s >= t_on - STEADY_WINDOW_S)]
        start = float(np.mean(before)) if before.size else float(run.params["start_mm"])
        m = step_metrics(
            run.time_s,
            run.position_mm,
            t_step_s=t_on,
            initial=start,
            reference=float(run.params["target_mm"]),
            settling_floor=SENSOR_STEP["position"],
        )
        out["position_step"] = m.as_dict()
    out["final_force_n"] = float(np.mean(run.force_n[run.time_s >= run.time_s[-1] - STEADY_WINDOW_S]))
    return out


def _describe_compliance(summary: Mapping[str, Any]) -> str:

    step = summary.get("position_step")
    if not step:
        return ""
    rise, settling = (_timing(step[f]) for f in ("rise_s", "settling_s"))
    return f"position rise {rise}, settling {settling}"


def _compliance_figures(
    runs: Sequence[RunData], experiment: str, out: Path, context: ReportContext
) -> list[Figure]:
    from bench.report import figures

    return figures.compliance_figures(runs, experiment, out)


def compliance_report() -> KindReport:
    """Compliance without a mass (Figures 16-17): the position step towards the target and the final force."""
    return KindReport(_compliance_summary, _describe_compliance, _compliance_figures)


def _deflection_summary(run: RunData, context: ReportContext) -> dict[str, Any]:
    from bench.report.analysis import deflection_of_run

    mass_kg, ks = float(run.params["mass_kg"]), float(run.params["ks_n_per_mm"])
    return {
        "deflection": deflection_of_run(run, context.deflection_delays_s).as_dict(),
        "theory_mm": mass_kg * TABLE3_GRAVITY_M_S2 / ks,
    }


def _describe_deflection(summary: Mapping[str, Any]) -> str:
    from bench.report.tables import fmt

    if "deflection" not in summary:
        return ""
    peak = fmt(summary["deflection"]["peak_mm"], "mm", 2)
    return f"peak deflection {peak} (theory {fmt(summary['theory_mm'], 'mm', 2)})"


def _deflection_figures(
    runs: Sequence[RunData], experiment: str, out: Path, context: ReportContext
) -> list[Figure]:
    from bench.report import figures

    if experiment != context.table3_experiment:
        return []
    figure = figures.deflection_figure(runs, experiment, context.table3, out)
    return [] if figure is None else [figure]


def deflection_report() -> KindReport:
    """Compliance with a mass (Table 3, Figure 18): the deflection after the mass is hung on."""
    return KindReport(_deflection_summary, _describe_deflection, _deflection_figures)


# --- excitation (identification data) -------------------------------------------------------------------


def _excitation_summary(run: RunData, context: ReportContext) -> dict[str, Any]:
    import numpy as np

    return {
        "pwm_mean": float(np.mean(run.pwm)),
        "pwm_std": float(np.std(run.pwm)),
        "position_range_mm": [float(run.position_mm.min()), float(run.position_mm.max())],
        "force_range_n": [float(run.force_n.min()), float(run.force_n.max())],
    }


def excitation_report(quantity: str, caption: str) -> KindReport:
    """A kind that drives the valves open loop to record identification data; ``quantity`` is the response
    drawn against the PWM."""

    def draw(runs: Sequence[RunData], experiment: str, out: Path, context: ReportContext) -> list[Figure]:
        from bench.report import figures

        figure = figures.excitation_figure(runs, experiment, quantity, out / f"fig_{experiment}.png", caption)
        return [] if figure is None else [figure]

    return KindReport(_excitation_summary, lambda summary: "", draw)


GENERIC_REPORT = KindReport(_excitation_summary, lambda summary: "", _no_figures)
"""What the report shows of a kind that states nothing else: PWM and the ranges of position and force."""
