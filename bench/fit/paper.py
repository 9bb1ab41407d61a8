"""The paper target: the paper's measured figures, read from the samples of the paper campaign's
experiments replayed in process on a candidate plant.

One evaluation does what ``pneumo-bench campaign run paper`` does for its experiment column (the valve
calibration first, then every run from a reset board with the campaign's registers and the calibration's),
for the runs the figures need, and what ``pneumo-bench identify`` does for eq 6 and eq 7; the figures come
from the report's own functions (:mod:`bench.report.sweeps`, :mod:`bench.report.analysis`,
:mod:`bench.report.statements`), so the fit reads them exactly as the campaign's report does.

Fitted on (role ``fit``): Table 1's sweep (median and worst rise and settling time, the e_ss median), the
paper's own step (its overshoot), Table 3 (the peak deflections) and the models identified on the plant
(eq 6: velocity gain, velocity pole, validation fit; eq 7: DC gain and the slow pole's time constant).
Held out (measured on the fitted plant, never fitted): Table 2's sweep, the Figure 13 multistep and Figure
17's ordering (the smaller ks, the slower the approach). Targets and tolerances are the issue's must-show
(docs/plant.md, "The fit").
"""

from __future__ import annotations

import asyncio
import math
import statistics
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bench.calibration.errors import CalibrationError
from bench.campaign.loader import load_campaign
from bench.campaign.schema import CampaignSpec, RunSpec, merge_tables
from bench.campaigns import FOLDER as CAMPAIGN_FOLDER
from bench.experiments.kinds import KINDS
from bench.fit.figures import Figure, loss
from bench.fit.identification import IdentificationFailed, identify_model
from bench.fit.inprocess import calibrate_valves, first_fault, run_plan
from bench.identify.arx import dc_gain, poles, velocity_gain
from bench.identify.paper import paper_model
from bench.report.analysis import step_of_run, table3_rows
from bench.report.metrics import MetricError, multistep_metrics
from bench.report.paper_data import TABLE1_POSITION, TABLE2_FORCE, TABLE3_DEFLECTION
from bench.report.runs import RunData
from bench.report.statements import compliance_statements
from bench.report.sweeps import summarize_sweep
from emulator.replay import Replay, ReplayError
from protocol.constants import PWM_MAX, TICK_PERIOD_S

COLUMN = "experiment"
TRAINING = ("table1", "table1_sweep", "table3")
"""The campaign's report roles (``[report]``) whose experiments the fit runs."""
HELD_OUT = ("table2", "table2_sweep", "compliance")
"""... and the ones it only measures on the result (with the position multistep)."""
MULTISTEP_KIND = "position_multistep"
STAGES = ("table1", "table3", "eq6", "eq7")
"""The evaluation's stages, the cheapest and most telling first: Table 1's runs, Table 3's runs, identify
position (eq 6), identify force (eq 7); a search can stop a candidate after the first stage whose figures
already cost more than the candidate it competes with."""

TIMING_TOLERANCE = 0.30
WORST_TOLERANCE = 0.50
TABLE3_TOLERANCE = 0.10
ESS_LIMIT_PCT = 0.1
ESS_SCALE_PCT = 0.25
"""Penalty scale of e_ss above its limit: the position e_ss is mostly the firmware's (dead zone, deadband,
integrator), so 0.25 % above the limit costs 1, not 25."""
OVERSHOOT_LIMIT_PCT = 5.0
EQ6_POLE_TOLERANCE = 0.1
EQ6_FIT_MIN_PCT = 85.0
MODEL_TOLERANCE = 0.15
FIT_PCT_SCALE = 5.0
"""Penalty scale of the validation fit below its minimum: 5 points below cost 1."""


@dataclass
class Evaluation:
    """One candidate's figures, the loss, and what failed (a failure's figures are NaN)."""

    figures: list[Figure]
    failures: list[str] = field(default_factory=list)
    device_s: float = 0.0
    wall_s: float = 0.0
    calibration: Mapping[str, float] = field(default_factory=dict)
    runs: list[RunData] = field(default_factory=list)
    partial: bool = False
    """Stopped early (``evaluate``'s ``bound``): the figures of the stages run, the loss a lower bound."""

    @property
    def loss(self) -> float:
        return loss(self.figures)

    def as_dict(self) -> dict[str, Any]:
        return {
            "loss": self.loss,
            "figures": [f.as_dict() for f in self.figures],
            "failures": list(self.failures),
            "device_s": self.device_s,
            "wall_s": self.wall_s,
            "calibration": dict(self.calibration),
            "partial": self.partial,
        }


def paper_references() -> dict[str, float]:
    """Eq 6's velocity gain (mm/s at PWM 255) and velocity pole, eq 7's DC gain and slow pole (from the
    paper's models as the protocol's gain banks hold them)."""
    pos, force = paper_model("position"), paper_model("force")
    p = poles(pos)
    k = int(np.argmin(np.abs(p - 1.0)))
    rest = np.delete(p, k)
    return {
        "eq6_gain_mm_s": velocity_gain(pos) * PWM_MAX / TICK_PERIOD_S,
        "eq6_pole": float(np.max(np.real(rest))),
        "eq7_gain_n_per_count": dc_gain(force),
        "eq7_pole": float(np.real(poles(force)[0])),
    }


def _tau(pole: float) -> float:
    return -TICK_PERIOD_S / math.log(pole) if 0.0 < pole < 1.0 else math.nan


class PaperTarget:
    """The paper campaign's experiment column as a fit target (module docstring)."""

    def __init__(self, campaign: Path | None = None) -> None:
        self.spec: CampaignSpec = load_campaign(campaign or CAMPAIGN_FOLDER / "paper.toml")
        report = self.spec.report
        self._names = {role: getattr(report, role) for role in (*TRAINING, *HELD_OUT)}
        runs = [r for r in self.spec.runs() if r.column == COLUMN]
        train = {self._names[r] for r in TRAINING}
        held = {self._names[r] for r in HELD_OUT}
        self.training_runs = [r for r in runs if r.experiment.name in train]
        self.held_out_runs = [
            r for r in runs if r.experiment.name in held or r.experiment.kind == MULTISTEP_KIND
        ]
        self.calibrate = self.spec.column(COLUMN).calibrate_valves
        self.references = paper_references()

    def device_s(self, held_out: bool = False) -> float:
        runs = self.training_runs + (self.held_out_runs if held_out else [])
        return sum(r.plan().device_s for r in runs)

    # -- one evaluation ------------------------------------------------------------------------------
    def evaluate(
        self,
        overrides: Mapping[str, Any],
        *,
        held_out: bool = False,
        keep_runs: bool = False,
        bound: float = math.inf,
    ) -> Evaluation:
        """The figures of the plant ``overrides`` (parameter tables over the emulator's defaults), stage by
        stage (:data:`STAGES`). With a finite ``bound`` the evaluation stops after the first stage whose
        figures already cost more than ``bound`` (``partial``: the loss is then a lower bound, enough for
        a search that only needs to know that the candidate loses, module docstring)."""
        t0 = time.perf_counter()
        failures: list[str] = []
        replays: dict[str, Replay] = {}

        def replay_for(run_plant: Mapping[str, Any]) -> Replay:
            key = repr(sorted(run_plant.items()))
            if key not in replays:
                replays[key] = Replay(merge_tables(overrides, run_plant))
            return replays[key]

        base = replay_for({})
        calibration: dict[str, float] = {}
        if self.calibrate:
            try:
                calibration = asyncio.run(calibrate_valves(base)).registers()
            except (CalibrationError, ReplayError) as exc:
                failures.append(f"valve calibration: {exc}")
        figures: list[Figure] = []
        runs: list[RunData] = []
        partial = False
        device = 0.0
        for stage in STAGES:
            if failures and failures[0].startswith("valve calibration"):
                figures += self._stage_figures(stage, [], {})
                continue
            stage_runs = [r for r in self.training_runs if r.experiment.name == self._names.get(stage, "")]
            if stage == "table1":
                stage_runs = [r for r in self.training_runs if r.experiment.name in self._table1_names]
            new_runs = [self._run(replay_for(r.plant_params), r, calibration, failures) for r in stage_runs]
            device += sum(r.plan().device_s for r in stage_runs)
            runs += new_runs
            models = {}
            if stage in ("eq6", "eq7"):
                kind = "position" if stage == "eq6" else "force"
                try:
                    models[kind] = identify_model(base, kind)
                except IdentificationFailed as exc:
                    failures.append(f"identify {kind}: {exc}")
            figures += self._stage_figures(stage, runs, models)
            if loss(figures) > bound and stage != STAGES[-1]:
                partial = True
                break
        if held_out and not partial:
            chosen = [
                self._run(replay_for(r.plant_params), r, calibration, failures) for r in self.held_out_runs
            ]
            device += sum(r.plan().device_s for r in self.held_out_runs)
            runs += chosen
            figures += self._held_out_figures(runs)
        return Evaluation(
            figures,
            failures,
            device_s=device,
            wall_s=time.perf_counter() - t0,
            calibration=calibration,
            runs=runs if keep_runs else [],
            partial=partial,
        )

    def _run(
        self, replay: Replay, run: RunSpec, calibration: Mapping[str, float], failures: list[str]
    ) -> RunData:
        data = run_plan(
            replay,
            run.plan(),
            {**run.registers, **calibration},
            key=run.key,
            column=run.column,
            experiment=run.experiment.name,
            variant=run.variant,
            params=run.params,
        )
        faults = first_fault(data)
        if data.status != "completed" or faults:
            failures.append(f"{run.key}: {faults or getattr(data, 'error', data.status)}")
            data.status = "failed"
        return data

    # -- figures -------------------------------------------------------------------------------------
    @property
    def _table1_names(self) -> set[str]:
        return {self._names["table1"] or "", self._names["table1_sweep"] or ""}

    def _stage_figures(self, stage: str, runs: Sequence[RunData], models: Mapping[str, Any]) -> list[Figure]:
        """The fitted figures of one stage from what it ran (NaN where a run or a model is missing)."""
        if stage == "table1":
            t1 = TABLE1_POSITION[COLUMN]
            return [
                *_sweep_figures(runs, self._names["table1_sweep"], "Table 1", t1, "fit"),
                Figure(
                    "Table 1 paper step overshoot",
                    _single(runs, self._names["table1"], "overshoot_pct"),
                    OVERSHOOT_LIMIT_PCT,
                    OVERSHOOT_LIMIT_PCT,
                    "at_most",
                    unit="%",
                ),
            ]
        if stage == "table3":
            return [
                Figure(
                    f"Table 3 peak ks {row['ks_n_per_mm']:g}",
                    _table3_peak(runs, self._names["table3"], row["ks_n_per_mm"]),
                    row["ni_mm"],
                    TABLE3_TOLERANCE,
                    "relative",
                    unit="mm",
                )
                for row in TABLE3_DEFLECTION
            ]
        figures = self._model_figures(models)
        return [f for f in figures if f.name.startswith("eq 6" if stage == "eq6" else "eq 7")]

    def _held_out_figures(self, runs: Sequence[RunData]) -> list[Figure]:
        return [
            *_sweep_figures(runs, self._names["table2_sweep"], "Table 2", TABLE2_FORCE[COLUMN], "held_out"),
            *_multistep_figures(runs, TABLE1_POSITION[COLUMN]),
            _ordering(runs, self._names["compliance"]),
        ]

    def _model_figures(self, models: Mapping[str, Any]) -> list[Figure]:
        ref = self.references
        pos, force = models.get("position"), models.get("force")
        nan = math.nan
        return [
            Figure(
                "eq 6 velocity gain",
                pos.gain if pos else nan,
                ref["eq6_gain_mm_s"],
                MODEL_TOLERANCE,
                "relative",
                unit="mm/s",
            ),
            Figure(
                "eq 6 velocity pole",
                pos.pole if pos else nan,
                ref["eq6_pole"],
                EQ6_POLE_TOLERANCE,
                "absolute",
            ),
            Figure(
                "eq 6 validation fit",
                pos.fit_pct if pos else nan,
                EQ6_FIT_MIN_PCT,
                FIT_PCT_SCALE,
                "at_least",
                unit="%",
            ),
            Figure(
                "eq 7 DC gain",
                force.gain if force else nan,
                ref["eq7_gain_n_per_count"],
                MODEL_TOLERANCE,
                "relative",
                unit="N/count",
            ),
            Figure(
                "eq 7 slow pole time constant",
                _tau(force.pole) if force else nan,
                _tau(ref["eq7_pole"]),
                MODEL_TOLERANCE,
                "relative",
                unit="s",
            ),
            Figure(
                "eq 7 slow pole",
                force.pole if force else nan,
                ref["eq7_pole"],
                MODEL_TOLERANCE,
                "relative",
                role="report",
            ),
            Figure(
                "eq 7 validation fit",
                force.fit_pct if force else nan,
                90.0,
                FIT_PCT_SCALE,
                "at_least",
                role="report",
                unit="%",
            ),
        ]


def _single(runs: Sequence[RunData], experiment: str | None, field_name: str) -> float:
    for run in runs:
        if run.experiment == experiment and run.completed:
            try:
                return float(getattr(step_of_run(run, "position"), field_name))
            except MetricError:
                return math.nan
    return math.nan


def _sweep_figures(
    runs: Sequence[RunData], experiment: str | None, table: str, paper: Mapping[str, float], role: str
) -> list[Figure]:
    summary = summarize_sweep(list(runs), experiment, paper, KINDS).get(COLUMN)
    out = []
    for key, label in (("rise_s", "rise"), ("settling_s", "settling")):
        fig = summary.figures[key] if summary else None
        median = fig.median if fig else math.nan
        worst = fig.worst if fig else math.nan
        out.append(
            Figure(
                f"{table} sweep {label} median", median, paper[key], TIMING_TOLERANCE, "relative", role, "s"
            )
        )
        out.append(
            Figure(f"{table} sweep {label} worst", worst, paper[key], WORST_TOLERANCE, "relative", role, "s")
        )
    ess = summary.figures["ess_pct"].median if summary else math.nan
    out.append(Figure(f"{table} sweep e_ss median", ess, ESS_LIMIT_PCT, ESS_SCALE_PCT, "at_most", role, "%"))
    return out


def _table3_peak(runs: Sequence[RunData], experiment: str | None, ks: float) -> float:
    for row in table3_rows(list(runs), experiment, (), COLUMN):
        if row.ks_n_per_mm == ks:
            return row.peak_mm
    return math.nan


def _multistep_figures(runs: Sequence[RunData], paper: Mapping[str, float]) -> list[Figure]:
    run = next((r for r in runs if r.kind == MULTISTEP_KIND and r.completed), None)
    steps = []
    if run is not None:
        try:
            steps = multistep_metrics(run.time_s, run.position_mm, run.setpoint)
        except MetricError:
            steps = []

    def med(name: str) -> float:
        values = [float(getattr(s, name)) for s in steps]
        if not values:
            return math.nan
        return statistics.median([v if math.isfinite(v) else math.inf for v in values])

    return [
        Figure(
            "Figure 13 multistep rise median",
            med("rise_s"),
            paper["rise_s"],
            TIMING_TOLERANCE,
            "relative",
            "held_out",
            "s",
        ),
        Figure(
            "Figure 13 multistep settling median",
            med("settling_s"),
            paper["settling_s"],
            TIMING_TOLERANCE,
            "relative",
            "held_out",
            "s",
        ),
        Figure(
            "Figure 13 multistep e_ss median",
            med("ess_pct"),
            ESS_LIMIT_PCT,
            ESS_SCALE_PCT,
            "at_most",
            "held_out",
            "%",
        ),
    ]


def _ordering(runs: Sequence[RunData], experiment: str | None) -> Figure:
    """Figure 17: the smaller ks, the later the rod reaches the target (the report's statement, 1 true, 0
    false, NaN undecided)."""
    order = compliance_statements(list(runs), experiment, COLUMN)[1]
    value = math.nan if order.holds is None or order.invalid else float(order.holds)
    return Figure("Figure 17 ordering (smaller ks, slower approach)", value, 1.0, 0.0, "true", "held_out")
