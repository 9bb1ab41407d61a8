"""Run a campaign: column by column, each run's plan on a board, each run into its own database.

The "simulation" column runs on the built-in emulator with the linear plant; the "experiment" and
"paper_law" columns on the built-in emulator with the nonlinear plant, or on whatever board answers at
``port`` (real hardware: fixture steps are then asked of the operator). On the emulator every run starts
from the same state: the fixture resets plant and board before it, so no result depends on what ran before.
Runs already completed in the results directory are skipped, so a resumed campaign continues at the first
run that did not complete; an interrupted attempt's database is kept beside it. The report is built from
the databases at the end.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import time
from collections.abc import AsyncIterator, Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from bench.calibration.document import calibration_document
from bench.calibration.model import VelocityModel, eq6_model, velocity_model
from bench.campaign.layout import RUN_PLANTS_DIR, ResultsDir
from bench.campaign.progress import ConsoleProgress
from bench.campaign.schema import HARDWARE_COLUMNS, CampaignSpec, ColumnSpec, ExperimentSpec, RunSpec
from bench.client import BoardClient
from bench.errors import DeviceError, NoAnswer
from bench.experiments import registers as reg
from bench.experiments.executor import PlanExecutor, RunLabels, RunOutcome
from bench.experiments.hands import Ask, EmulatorHands, OperatorHands, ask_on_terminal, check_mounting
from bench.experiments.kinds import KINDS
from bench.recording import RecordStream
from bench.records import run_event
from bench.report.build import ReportFiles, ReportInputs, build_report
from bench.store import RUN_STATUS_COMPLETED, RunStore, export_run_csv
from bench.workflows.calibration import calibrate_valves, save_calibration
from bench.workflows.recorded import recorded_telemetry
from bench.workflows.session import EmulatorOptions, SessionOptions, open_session
from protocol.constants import DEFAULT_BAUD, TICK_PERIOD_S, Mode

EMULATOR_SPEED = "max"
"""The built-in emulator runs in lockstep, as fast as the bench grants ticks."""

REQUEST_WINDOW: int = 4
"""Requests a campaign's client keeps in flight: lockstep grants go without waiting for each reply (the
device still runs exactly the ticks granted, so the records are those of a window of 1)."""

PLANTS_DIR = RUN_PLANTS_DIR
"""Folder of the results directory holding the plant parameter files given to the emulator."""

PLANT_FILE_HASH_CHARS = 10
"""Hex digits of the parameters' hash in a plant parameter file's name."""


@dataclass
class CampaignResult:
    """What a campaign run (or resume) did."""

    results: ResultsDir
    report: ReportFiles | None
    """None when the run was asked for no report (a sweep task reduces its databases itself)."""
    runs_done: int
    runs_skipped: int
    device_s: float
    """Device time of the runs executed now (plans' full length, setup phases included)."""
    wall_s: float
    samples: int
    lost_samples: int
    failures: list[tuple[str, str]]
    """(run key, error) of the runs that failed this time (a resume runs them again)."""
    link_failures: list[str] = field(default_factory=list)
    """The keys of those whose last attempt the link failed (no valid answer), not the board: the ones
    another attempt may end otherwise on the emulator, which replays a run bit for bit."""
    link: dict[str, int] = field(default_factory=dict)
    """The request channels' counters summed over the campaign's links (:class:`bench.client.RequestStats`
    fields, and ``writes_resolved_by_read_back``): how hard the link made the campaign work."""


def describe_column(column: ColumnSpec, port: str | None) -> str:
    """What runs a column, for the report."""
    if column.name in HARDWARE_COLUMNS and port:
        return f"the board at {port}"
    equations = "eq (6)/(7)" if column.plant == "linear" else "physical model"
    return f"built-in emulator, {column.plant} plant ({equations})"


def plant_impl_of(where: ColumnRun, results: ResultsDir) -> str | None:
    """What integrated a run's plant: the campaign's ``--plant-impl`` for a physical plant, "python" for the
    linear one (it has no other), None on hardware."""
    if where.hardware:
        return None
    if where.column.plant != "nonlinear":
        return "python"
    return str(results.info().get("plant_impl", "python"))


def report_inputs(spec: CampaignSpec, results: ResultsDir, port: str | None) -> ReportInputs:
    """The report's inputs for this campaign's results directory."""
    runs = spec.runs()
    return ReportInputs(
        name=spec.name,
        description=spec.description,
        campaign_file=str(results.info().get("source", spec.path)),
        campaign_sha256=spec.sha256,
        columns={c.name: describe_column(c, port) for c in spec.columns},
        firmware=str(results.info().get("firmware", "python")),
        plant_impl=str(results.info().get("plant_impl", "python")),
        db_paths=[results.db_path(r) for r in runs],
        table1=spec.report.table1,
        table2=spec.report.table2,
        table3=spec.report.table3,
        table1_sweep=spec.report.table1_sweep,
        table2_sweep=spec.report.table2_sweep,
        compliance=spec.report.compliance,
        deflection_delays_s=spec.report.deflection_delays_s,
        kinds=KINDS,
        experiments={e.name: e.kind for e in spec.experiments},
        params={e.name: _file_params(e) for e in spec.experiments},
    )


def _file_params(experiment: ExperimentSpec) -> dict[str, object]:
    """An experiment's parameters as the file states them (a sweep as its list of values)."""
    params: dict[str, object] = dict(experiment.params)
    if experiment.sweep is not None:
        params[experiment.sweep[0]] = list(experiment.sweep[1])
    return params


def plant_params_file(results: ResultsDir, column: ColumnSpec, params: Mapping[str, Any]) -> Path | None:
    """Write the plant parameter overrides as the emulator's ``--plant-params`` file (JSON); None if none."""
    if not params:
        return None
    text = json.dumps({"kind": column.plant, **params}, indent=2, sort_keys=True)
    digest = hashlib.sha256(text.encode()).hexdigest()[:PLANT_FILE_HASH_CHARS]
    path = results.root / PLANTS_DIR / f"{column.name}-{digest}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n")
    return path


@contextlib.asynccontextmanager
async def open_column(
    spec: CampaignSpec,
    column: ColumnSpec,
    port: str | None,
    baudrate: int,
    plant_file: Path | None = None,
    window: int = REQUEST_WINDOW,
) -> AsyncIterator[BoardClient]:
    """A client for ``column``: the hardware at ``port`` (experiment column) or a fresh built-in emulator
    (with ``plant_file`` as its ``--plant-params``), keeping ``window`` requests in flight; the board is
    left idle."""
    options = SessionOptions(
        port=port if column.name in HARDWARE_COLUMNS and port else None,
        baudrate=baudrate,
        emulator=EmulatorOptions(
            plant=column.plant, boards=1, seed=spec.seed, speed=EMULATOR_SPEED, plant_params=plant_file
        ),
    )
    async with open_session(options, window=window) as session:
        try:
            yield session.client
        finally:
            with contextlib.suppress(Exception):
                await session.client.write(spec.board, {reg.MODE: int(Mode.IDLE)})


def _export_csv(run: RunSpec, results: ResultsDir, outcome: RunOutcome) -> None:
    out = results.csv_dir(run)
    out.mkdir(parents=True, exist_ok=True)
    with RunStore.open(outcome.db_path) as store:
        export_run_csv(store, outcome.run_id, out)


def _groups(runs: list[RunSpec], hardware: bool) -> list[list[RunSpec]]:
    """Consecutive runs sharing the same emulated plant (one emulator each); one group on hardware."""
    groups: list[list[RunSpec]] = []
    for run in runs:
        if groups and (hardware or groups[-1][0].plant_params == run.plant_params):
            groups[-1].append(run)
        else:
            groups.append([run])
    return groups


RUN_ATTEMPTS: int = 2
"""A run that fails on the link, or on the device of a hardware column, is tried once more before it is
marked failed (each attempt's database is kept; the run's metadata counts the attempts). The built-in
emulator replays a run bit for bit (the fixture resets plant and board before it, in lockstep): a refusal
of its board would come again, so it is not tried again."""


@dataclass(frozen=True)
class ColumnRun:
    """What every run of a column shares: where it runs, its fixture hands, and the valve calibration."""

    column: ColumnSpec
    hardware: bool
    calibration: Mapping[str, Any] | None = None
    """The calibration document (``pneumo-bench calibrate``'s) whose registers every run writes."""


async def _one_run(
    executor: PlanExecutor,
    run: RunSpec,
    where: ColumnRun,
    results: ResultsDir,
    progress: ConsoleProgress,
    failures: list[tuple[str, str]],
    stream: RecordStream,
    campaign: str,
    link_failures: list[str] | None = None,
) -> RunOutcome | None:
    """Execute one run into its database (an earlier attempt set aside), trying once more when the link,
    or the device of a hardware column, fails it (:data:`RUN_ATTEMPTS`); None when it failed, its key then
    in ``failures`` (and in ``link_failures`` when the link failed it)."""
    registers = dict(run.registers)
    if where.calibration is not None:
        registers.update(where.calibration["registers"])
    db = results.db_path(run)
    db.parent.mkdir(parents=True, exist_ok=True)
    plan = run.plan()
    for attempt in range(1, RUN_ATTEMPTS + 1):
        results.set_aside(run)
        progress.run_started(run.key, plan.device_s)
        try:
            outcome = await executor.run(
                plan,
                db_path=db,
                experiment=run.experiment.name,
                registers=registers,
                campaign_path=results.campaign_copy,
                extra_metadata={
                    "run": {
                        "key": run.key,
                        "column": run.column,
                        "experiment": run.experiment.name,
                        "kind": run.experiment.kind,
                        "variant": run.variant,
                        "repeat": run.repeat,
                        "params": dict(run.params),
                        "attempt": attempt,
                    },
                    "plant": "hardware" if where.hardware else where.column.plant,
                    "plant_impl": plant_impl_of(where, results),
                    "plant_params": {} if where.hardware else dict(run.plant_params),
                    "campaign_source": str(results.info().get("source", "")),
                    "valve_calibration": where.calibration,
                },
                progress=progress.ticks,
                stream=stream,
                labels=RunLabels(campaign=campaign, experiment=run.experiment.name, run=run.key),
            )
        except DeviceError as exc:  # the board refused a step, or the link lost it
            on_link = isinstance(exc, NoAnswer)
            if attempt < RUN_ATTEMPTS and (on_link or where.hardware):
                progress.message(f"{run.key}: attempt {attempt} failed ({exc}); trying once more")
                continue
            failures.append((run.key, str(exc)))
            if on_link and link_failures is not None:
                link_failures.append(run.key)
            progress.run_failed(run.key, str(exc))
            return None
        if outcome.status == RUN_STATUS_COMPLETED:
            _export_csv(run, results, outcome)
        progress.run_finished(run.key, outcome.status, outcome.samples, outcome.lost_samples, outcome.wall_s)
        return outcome
    return None


def _position_model(spec: CampaignSpec) -> VelocityModel:
    """The campaign's position bank as the model the valve calibration's knee matches (eq 6 by default)."""
    regs = spec.registers
    names = [f"POSITION_A{i}" for i in (1, 2, 3)] + [f"POSITION_C{i}" for i in (1, 2, 3)]
    if not all(n in regs for n in names):
        return eq6_model()
    a = [regs[f"POSITION_A{i}"] for i in (1, 2, 3)]
    b = [regs[f"POSITION_C{i}"] for i in (1, 2, 3)]
    return velocity_model(a, b, TICK_PERIOD_S, f"campaign {spec.name} [gains.position]")


CALIBRATION_EXPERIMENT = "valve_calibration"
"""Experiment name of a column's valve calibration in its run database (``calibration-<column>.N.db``)."""


def _calibration_db(results: ResultsDir, column: ColumnSpec) -> Path:
    """A new database for the column's calibration samples, beside its document (an earlier one is kept)."""
    n = 1
    while (path := results.root / f"calibration-{column.name}.{n}.db").exists():
        n += 1
    return path


async def _calibrate(
    spec: CampaignSpec,
    column: ColumnSpec,
    client: BoardClient,
    results: ResultsDir,
    progress: ConsoleProgress,
    stream: RecordStream,
) -> dict[str, Any]:
    """Measure the column's valves (the board idle, as the fixture reset left it), save the document in the
    results directory and return it. What the board streams meanwhile is recorded in a database of its own
    and published to the campaign's views (a live dashboard sees the calibration move the rod)."""
    progress.message(f"column '{column.name}': calibrating the valves (docs/calibration.md)")
    if await client.fixture_present():
        await client.reset_board(spec.board)
    async with recorded_telemetry(
        client,
        spec.board,
        _calibration_db(results, column),
        stream,
        experiment=CALIBRATION_EXPERIMENT,
        campaign=spec.name,
        run_key=f"{column.name}/{CALIBRATION_EXPERIMENT}",
        column=column.name,
    ):
        calibration = await calibrate_valves(
            client,
            spec.board,
            model=_position_model(spec),
            progress=lambda step: progress.step(f"calibrating the valves: {step.detail}"),
        )
    path = save_calibration(
        results.root / f"calibration-{column.name}.json", calibration_document(calibration)
    )
    regs = ", ".join(f"{k} {v:g}" for k, v in calibration.registers().items())
    progress.message(f"column '{column.name}': measured {regs}")
    zones = calibration.deadzone
    return {
        "file": path.name,
        "registers": calibration.registers(),
        "deadzone_pwm": {"extend": zones.extend.deadzone_pwm, "retract": zones.retract.deadzone_pwm},
        "knee_speed_mm_s": round(calibration.knee.target_speed_mm_s, 2),
    }


async def run_campaign(
    spec: CampaignSpec,
    results: ResultsDir,
    *,
    port: str | None = None,
    baudrate: int = DEFAULT_BAUD,
    progress: ConsoleProgress | None = None,
    ask: Ask = ask_on_terminal,
    stream: RecordStream | None = None,
    report: bool = True,
    window: int = REQUEST_WINDOW,
) -> CampaignResult:
    """Run every run of ``spec`` not yet completed in ``results``, then build the report (unless
    ``report`` is False: the figures cost a sweep task as much as a short run). The clients keep
    ``window`` requests in flight (1: each waits for its reply; the records are the same either way).

    ``stream``'s views (e.g. the MQTT view) see every recorded sample and every campaign and run event,
    after the run databases have them; nothing waits for a view.
    """
    stream = stream if stream is not None else RecordStream()
    stream.publish(run_event("campaign_started", campaign=spec.name, detail={"file": str(spec.path)}))
    try:
        result = await _run_campaign(spec, results, port, baudrate, progress, ask, stream, report, window)
    except BaseException as exc:
        error = str(exc) or type(exc).__name__
        stream.publish(run_event("campaign_failed", campaign=spec.name, error=error))
        raise
    stream.publish(run_event("campaign_finished", campaign=spec.name))
    return result


async def _run_campaign(
    spec: CampaignSpec,
    results: ResultsDir,
    port: str | None,
    baudrate: int,
    progress: ConsoleProgress | None,
    ask: Ask,
    stream: RecordStream,
    report: bool,
    window: int,
) -> CampaignResult:
    wall0 = time.monotonic()
    runs = spec.runs()
    progress = progress or ConsoleProgress(len(runs), spec.device_s())
    tally = CampaignResult(
        results=results,
        report=None,
        runs_done=0,
        runs_skipped=0,
        device_s=0.0,
        wall_s=0.0,
        samples=0,
        lost_samples=0,
        failures=[],
    )
    for column in spec.columns:
        pending: list[RunSpec] = []
        for run in (r for r in runs if r.column == column.name):
            if results.completed(run):
                tally.runs_skipped += 1
                progress.skipped(run.key, run.plan().device_s)
            else:
                pending.append(run)
        if not pending:
            continue
        hardware = column.name in HARDWARE_COLUMNS and port is not None
        calibration: dict[str, Any] | None = None  # the column's valves are measured once, on its first group
        for group in _groups(pending, hardware):
            session = _GroupSession(spec, column, hardware, port, baudrate, window, ask, stream, progress)
            calibration = await session.run(group, calibration, tally)
    if report:
        progress.message("building the report")
        tally.report = build_report(report_inputs(spec, results, port), results.root)
    tally.wall_s = time.monotonic() - wall0
    return tally


@dataclass(frozen=True)
class _GroupSession:
    """How one group of a column's runs is run: in one session of the column (one plant-parameter file on
    the emulator, every run of a hardware column), the board's hands and valve calibration shared."""

    spec: CampaignSpec
    column: ColumnSpec
    hardware: bool
    port: str | None
    baudrate: int
    window: int
    ask: Ask
    stream: RecordStream
    progress: ConsoleProgress

    async def run(
        self, group: list[RunSpec], calibration: dict[str, Any] | None, tally: CampaignResult
    ) -> dict[str, Any] | None:
        """Run ``group`` in a session of its own, counting into ``tally``; the column's calibration (measured
        now when the column asks for one and none was measured yet)."""
        spec, column, results, progress = self.spec, self.column, tally.results, self.progress
        plant_file = None if self.hardware else plant_params_file(results, column, group[0].plant_params)
        where = describe_column(column, self.port)
        if plant_file is not None:
            where += f", plant parameters {json.dumps(dict(group[0].plant_params), sort_keys=True)}"
        progress.message(f"column '{column.name}': {where}")
        async with open_column(spec, column, self.port, self.baudrate, plant_file, self.window) as client:
            hands = (
                EmulatorHands(client, spec.board)
                if await client.fixture_present()
                else OperatorHands(self.ask)
            )
            # a mass experiment on a horizontal cylinder is refused before anything of the group runs
            for run in group:
                if run.plan().hangs_mass:
                    await check_mounting(hands, run.plan(), run.experiment.name)
            if column.calibrate_valves and calibration is None:
                calibration = await _calibrate(spec, column, client, results, progress, self.stream)
            executor = PlanExecutor(client, spec.board, hands, period_ticks=spec.telemetry_period_ticks)
            column_run = ColumnRun(column, self.hardware, calibration)
            for run in group:
                outcome = await _one_run(
                    executor, run, column_run, results, progress, tally.failures, self.stream, spec.name,
                    tally.link_failures,
                )  # fmt: skip
                if outcome is None:
                    continue
                tally.runs_done += 1
                tally.samples += outcome.samples
                tally.lost_samples += outcome.lost_samples
                tally.device_s += outcome.device_s
        # counted after the column's session ended: its last write (the board idle) included
        stats = client.request_stats
        for f in fields(stats):
            tally.link[f.name] = tally.link.get(f.name, 0) + getattr(stats, f.name)
        tally.link["writes_resolved_by_read_back"] = (
            tally.link.get("writes_resolved_by_read_back", 0) + client.writes_resolved_by_read_back
        )
        return calibration
