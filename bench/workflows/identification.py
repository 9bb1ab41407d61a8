"""``pneumo-bench identify`` as a library call: pilot, acquire, fit.

On a board it runs two excitations in one command, an estimation run and a separate validation run
(balanced +-255 square-wave bursts with the rod free for position, from the board's own generator with
SQUARE_HIGH_TICKS by default, ``excitation="host"`` for host-scheduled PWM_OPEN_LOOP writes; PRBS with the rod
clamped for force; the clamp through the fixture on the emulator, by the operator on hardware), logs both into
``ident.db`` in the output folder, then fits. For position a short pilot run comes first (its own run in
``ident.db``): three periods of the bursts' +-255 square wave whose full-speed extend and retract rates and
reversal lags give the balanced duty's retract ratio (a given ``retract_ratio`` skips it). Every position
burst, the pilot's too, opens with short pulses that pressurise the chambers the holds vent
(IDENT_SQUARE_BURSTS). A run that trips a fault or carries the rod out of the board's soft limits fails the
command with what happened (:func:`run_checked`) instead of leaving the fault for the next run. A CSV
record is fitted without a board. Output: ``model.json``, ``report.md`` and its figures
(:mod:`bench.report.identification`).

:func:`run_identification` does the whole command from an :class:`IdentifyOptions`; :func:`run_pilot`,
:func:`acquire` and :func:`fit` are its steps, each usable alone (the first two on an open client).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bench.client import BoardClient
from bench.errors import DeviceError, UsageError
from bench.experiments import registers as reg
from bench.experiments.executor import PlanExecutor
from bench.experiments.hands import EmulatorHands, OperatorHands
from bench.experiments.ident_plans import (
    balanced_square_plan,
    board_square_plan,
    pilot_square_plan,
    pressurise_ticks,
)
from bench.experiments.kinds import KINDS
from bench.experiments.params import check_params
from bench.experiments.plan import Plan
from bench.identify.data import IdentData
from bench.identify.errors import DataError, ExcitationError
from bench.identify.model_file import ModelFile
from bench.identify.options import IDENT_DETRENDS, Criterion
from bench.identify.pilot_rates import PilotError, check_inside_stroke, half_period_rates, pilot_rates
from bench.identify.pipeline import DetrendChoice, Identification, identify, identify_choosing_detrend
from bench.identify.structures import parse_structures
from bench.report.identification import write_report
from bench.store import RunStore, SampleRecord
from bench.workflows.identify_settings import (
    IDENT_DETREND_MARGIN_PCT,
    IDENT_MIN_FIT_PCT,
    IDENT_PILOT,
    IDENT_PILOT_MIN_HALVES,
    IDENT_PILOT_MIN_RATE_MM_S,
    IDENT_PILOT_MIN_SAMPLES,
    IDENT_PILOT_RATIO_RANGE,
    IDENT_PILOT_RERUN_FRACTION,
    IDENT_PILOT_RUNS,
    IDENT_PILOT_STEADY_FRACTION,
    IDENT_PILOT_STOP_MARGIN_MM,
    IDENT_POOR_FIT_PCT,
    IDENT_PRBS_PARAMS,
    IDENT_PRBS_VALIDATION,
    IDENT_SQUARE_BURSTS,
    IDENT_SQUARE_SEED,
    IDENT_TIME_TOLERANCE,
    IDENT_VALIDATION_SEED_OFFSET,
    MODELS,
    IdentifyOptions,
    check_options,
    csv_detrends,
    mean_burst_s,
)
from bench.workflows.loaders import (
    BENCH_EXPORT_COLUMNS,
    RowFilter,
    load_csv,
    load_run,
    read_columns,
    read_header,
)
from bench.workflows.model_files import save_model
from bench.workflows.session import open_session
from protocol.constants import ErrorCode, FaultBit, Mode

RUN_DB = "ident.db"
MODEL_JSON = "model.json"

RETRACT_RATIO_GIVEN = "--retract-ratio"
"""model.json's ``retract_ratio_source`` for a ratio given rather than measured (the flag that gives it)."""

Progress = Callable[[str, int, int], None]
"""Acquisition progress: called with (run role: ``pilot``, ``estimation`` or ``validation``, plan ticks done,
plan ticks in all) as device time advances."""


def _run_names(sources: list[str]) -> str:
    """``run1/board0x10, run2/board0x10`` for the sources of the pilot's runs."""
    return ", ".join(source.rsplit("#", 1)[-1] for source in sources)


@dataclass(frozen=True)
class BalancedDuty:
    """The position square wave's balanced duty: the retract ratio T_r / T_e, where it came from (the pilot
    run in ``ident.db`` or :data:`RETRACT_RATIO_GIVEN`) and, after a pilot, what the pilot measured
    (:meth:`bench.identify.pilot_rates.PilotRates.summary` and its run)."""

    retract_ratio: float
    source: str
    pilot: Mapping[str, Any] | None = None

    def model_keys(self) -> dict[str, object]:
        """model.json's ``retract_ratio``, ``retract_ratio_source`` and (after a pilot run) ``pilot``."""
        keys: dict[str, object] = {"retract_ratio": self.retract_ratio, "retract_ratio_source": self.source}
        if self.pilot is not None:
            keys["pilot"] = dict(self.pilot)
        return keys

    def lines(self) -> list[str]:
        """The report's lines on the balanced duty (the command prints them too)."""
        ratio = float(self.retract_ratio)
        pilot = self.pilot
        if pilot is None:
            return [f"- balanced duty: retract ratio T_r / T_e = {ratio:.4g}, given by {RETRACT_RATIO_GIVEN}"]
        lines = [
            f"- balanced duty: retract ratio T_r / T_e = {ratio:.4g}, "
            f"measured by the pilot run {pilot['run']}",
            f"- pilot: full-speed extend {pilot['extend_mm_s']:.4g} mm/s "
            f"(lag {pilot['extend_lag_s'] * 1e3:.0f} ms), retract {pilot['retract_mm_s']:.4g} mm/s "
            f"(lag {pilot['retract_lag_s'] * 1e3:.0f} ms), rate ratio {pilot['rate_ratio']:.4g}; "
            f"zero drift at T_e = {pilot['extend_time_s']:g} s: {pilot['measured_ratio']:.4g} "
            f"(run at {pilot['run_at_ratio']:.4g}; pilot {_run_names(pilot['runs'])})",
        ]
        if pilot["clamped"]:
            lo, hi = IDENT_PILOT_RATIO_RANGE
            lines.append(f"- WARNING: the measured ratio was clamped to {lo:g}..{hi:g}")
        return lines


@dataclass(frozen=True)
class ExcitationPlans:
    """The estimation and validation plans of one identification, the board mode whose samples are kept
    (the excitation's) and how many ticks at the start of each stretch in that mode are left out (a warm-up
    in the same mode: the host-scheduled square wave's)."""

    estimation: Plan
    validation: Plan
    mode: int
    skip_ticks: int = 0


@dataclass(frozen=True)
class Acquisition:
    """What :func:`acquire` recorded: both records, the run database and its runs, and (position) the
    balanced duty."""

    estimation: IdentData
    validation: IdentData
    db_path: Path
    run_ids: tuple[int, ...]
    balance: BalancedDuty | None = None


@dataclass(frozen=True)
class IdentifyResult:
    """What :func:`fit` (and :func:`run_identification`) produced and wrote."""

    identification: Identification
    model: ModelFile
    model_json: Path
    report: Path
    criterion: Criterion
    balance: BalancedDuty | None = None
    detrend_choice: DetrendChoice | None = None
    advice: tuple[str, ...] = ()
    """What to try when the fit is poor (empty when it is not)."""
    rows: CsvRows | None = None
    """For a CSV: which rows were fitted and why."""

    def summary(self) -> dict[str, object]:
        """The command's ``--json`` summary of the model file."""
        chosen = self.identification.chosen
        extra = self.model.extra
        summary: dict[str, object] = {
            "model_json": str(self.model_json),
            "report": str(self.report),
            "structure": str(chosen.structure),
            "fit_pct": chosen.fit_pct,
            "fpe": chosen.fpe,
            "stable": chosen.stable,
            "poles": extra["poles"],
            "picks": extra["picks"],
        }
        if self.balance is not None:
            summary["retract_ratio"] = self.balance.retract_ratio
        summary["detrend"] = self.identification.detrend
        if self.detrend_choice is not None:
            summary["detrend_fits"] = self.detrend_choice.fits
        if self.advice:
            summary["advice"] = list(self.advice)
        if self.rows is not None:
            summary["csv_rows"] = [str(f) for f in self.rows.where]
        if "paper_poles" in extra:
            summary["paper_equation"] = extra["paper_equation"]
            summary["paper_poles"] = extra["paper_poles"]
        return summary


def _stamp() -> str:
    return datetime.now(UTC).strftime("%Y%m%d-%H%M%S")


def excitation_plans(options: IdentifyOptions, retract_ratio: float | None = None) -> ExcitationPlans:
    """The estimation and validation plans for ``options.model`` and the board mode whose samples are kept.

    Position: balanced +-255 square-wave bursts, the validation run with other periods (seed
    IDENT_VALIDATION_SEED_OFFSET further on): from the board's generator, one period per burst,
    excitation mode kept (``excitation="board"``, the default), or host-scheduled open-loop duties with a
    new period each period, open-loop mode kept (``excitation="host"``). Force: the board's PRBS with the
    rod clamped, the validation run another m-sequence (IDENT_PRBS_VALIDATION). Both runs have the same
    length. ``retract_ratio`` (position) replaces IDENT_SQUARE_BURSTS's nominal one.
    """
    if options.model == "position":
        bursts = dict(IDENT_SQUARE_BURSTS)
        if options.duration_s is not None:
            bursts["bursts"] = max(1, round(options.duration_s / mean_burst_s()))
        if retract_ratio is not None:
            bursts["retract_ratio"] = retract_ratio
        on_board = options.on_board_generator
        build, kept = (
            (board_square_plan, Mode.EXCITATION) if on_board else (balanced_square_plan, Mode.OPEN_LOOP)
        )
        kind = "ident_board_square" if on_board else "ident_balanced_square"
        estimation = build(**bursts, seed=IDENT_SQUARE_SEED, kind=kind)
        validation = build(
            **bursts,
            seed=IDENT_SQUARE_SEED + IDENT_VALIDATION_SEED_OFFSET,
            kind=f"{kind}_val",
        )
        skip = 0 if on_board else _pressurise_ticks(bursts)  # the host's pulses share the kept mode
        return ExcitationPlans(estimation, validation, int(kept), skip)
    spec = MODELS.get(options.model or "")
    if spec is None:
        raise UsageError(
            f"no identification of a {options.model!r} model: expected one of {', '.join(MODELS)}"
        )
    kind_def = KINDS[spec["kind"]]
    plans = []
    for extra in ({}, IDENT_PRBS_VALIDATION):
        given = {**IDENT_PRBS_PARAMS, **extra}
        if options.clamp_mm is not None:
            given["clamp_mm"] = options.clamp_mm
        if options.duration_s is not None:
            given["duration_s"] = options.duration_s
        params, _ = check_params(kind_def.params, given, prefix="")
        kind_def.check(params)
        plans.append(kind_def.build(params))
    return ExcitationPlans(plans[0], plans[1], int(Mode.EXCITATION))


def _pressurise_ticks(params: Mapping[str, Any]) -> int:
    return pressurise_ticks(int(params["pressurise_periods"]), float(params["pressurise_half_s"]))


def _role_progress(progress: Progress | None, role: str) -> Callable[[int, int], None] | None:
    return None if progress is None else functools.partial(progress, role)


def _fault_names(faults: int) -> str:
    return ", ".join(f.name or "" for f in FaultBit if f & faults) or f"0x{faults:02X}"


PILOT_ADVICE: str = (
    "check the air supply and the soft limits (SOFT_MIN, SOFT_MAX), or pass --retract-ratio to skip the pilot"
)
"""What to try when the pilot run trips a fault or leaves the soft limits."""


def burst_advice(balance: BalancedDuty | None) -> str:
    """What to try when an estimation or validation run trips a fault or leaves the soft limits."""
    if balance is None:
        return "check the air supply and the soft limits (SOFT_MIN, SOFT_MAX)"
    origin = "given" if balance.pilot is None else "measured by the pilot"
    return (
        f"the balanced duty (retract ratio {balance.retract_ratio:.4g}, {origin}) did not keep the rod in "
        "the stroke: check the air supply and the soft limits (SOFT_MIN, SOFT_MAX), or give another "
        "--retract-ratio"
    )


async def run_checked(
    executor: PlanExecutor,
    plan: Plan,
    role: str,
    db_path: Path,
    options: IdentifyOptions,
    progress: Progress | None,
    advice: str,
) -> tuple[int, tuple[float, float]]:
    """Run one identification plan and refuse it, with :class:`ExcitationError` (exit 1), when the board
    latched a fault while it ran (a write refused for it, a fault in the recorded samples or still latched
    after the run) or the rod left the board's soft limits. Returns the run's id and the soft limits
    (SOFT_MIN, SOFT_MAX) in mm. Each run prepares the board by clearing its faults, so a fault this does not
    report would be lost, and the run after it would fail on it or fit records cut short by it."""
    client, board = executor.client, executor.board
    purpose = "pilot run: retract ratio" if role == "pilot" else f"{role} run"
    runs_before = _run_count(db_path)
    try:
        outcome = await executor.run(
            plan,
            db_path=db_path,
            experiment=plan.kind,
            registers=options.run_registers(),
            extra_metadata={"purpose": f"identification of the {options.model} model ({purpose})"},
            progress=_role_progress(progress, role),
        )
        run_id: int | None = outcome.run_id
        refused: DeviceError | None = None
    except DeviceError as exc:
        if exc.code != ErrorCode.FAULT_ACTIVE:
            raise
        run_id, refused = None, exc
    state = await client.read(board, [reg.SOFT_MIN, reg.SOFT_MAX, reg.FAULTS])
    limits = (float(state[reg.SOFT_MIN]), float(state[reg.SOFT_MAX]))
    latched = int(state[reg.FAULTS])
    samples: list[SampleRecord] = []
    where = f"the {role} run"
    if run_id is not None or _run_count(db_path) > runs_before:  # else it failed before its record opened
        with RunStore.open(db_path) as store:
            info = store.run(run_id) if run_id is not None else store.runs()[-1]
            samples = store.samples(info.run_id, board)
        run_id = info.run_id
        where = f"the {role} run (run {run_id} in {db_path})"
    faulted = next((s for s in samples if s.faults), None)
    if faulted is not None or latched or refused is not None:
        names = _fault_names(faulted.faults if faulted is not None else latched)
        at = ""
        if faulted is not None:
            at = f" at t = {faulted.time_s:.2f} s with the rod at {faulted.position_mm:.1f} mm"
        elif run_id is None:
            at = " before its record window opened (in the warm-up burst before it)"
        raise ExcitationError(
            f"{where} latched {names}{at} (soft limits {limits[0]:g}..{limits[1]:g} mm); the board idled "
            f"the valves and the run is unusable: {advice}"
        ) from refused
    if samples:
        low = min(s.position_mm for s in samples)
        high = max(s.position_mm for s in samples)
        if low < limits[0] or high > limits[1]:
            raise ExcitationError(
                f"{where}: the rod reached {low:.1f}..{high:.1f} mm, outside the soft limits "
                f"{limits[0]:g}..{limits[1]:g} mm: {advice}"
            )
    assert run_id is not None  # a run that ended without a fault has recorded its window
    return run_id, limits


def _run_count(db_path: Path) -> int:
    if not db_path.exists():
        return 0
    with RunStore.open(db_path) as store:
        return len(store.runs())


async def run_pilot(
    options: IdentifyOptions, executor: PlanExecutor, db_path: Path, progress: Progress | None = None
) -> BalancedDuty:
    """The position pilot (IDENT_PILOT, each pass its own run in ``db_path``) and the retract ratio it
    measures: a pass whose measured ratio differs from the one it ran at by more than
    IDENT_PILOT_RERUN_FRACTION is run again at the measured one, up to IDENT_PILOT_RUNS passes, and the last
    pass gives the ratio. A pass that trips a fault or comes within IDENT_PILOT_STOP_MARGIN_MM of the
    board's soft limits, or shows no motion, raises :class:`bench.identify.pilot_rates.PilotError` (a device
    error, exit 1)."""
    ratio = float(IDENT_PILOT["retract_ratio"])
    runs: list[str] = []
    while True:
        duty = await _pilot_pass(options, executor, db_path, progress, ratio)
        runs.append(duty.source)
        assert duty.pilot is not None
        measured = float(duty.pilot["measured_ratio"])
        if len(runs) == IDENT_PILOT_RUNS or abs(measured / ratio - 1.0) <= IDENT_PILOT_RERUN_FRACTION:
            return BalancedDuty(duty.retract_ratio, duty.source, {**duty.pilot, "runs": runs})
        ratio = duty.retract_ratio


async def _pilot_pass(
    options: IdentifyOptions, executor: PlanExecutor, db_path: Path, progress: Progress | None, ratio: float
) -> BalancedDuty:
    """One pilot run at the retract ratio ``ratio`` and what it measured."""
    on_board = options.on_board_generator
    params = {**IDENT_PILOT, "retract_ratio": ratio}
    plan = pilot_square_plan(**params, on_board=on_board)
    try:
        run_id, limits = await run_checked(executor, plan, "pilot", db_path, options, progress, PILOT_ADVICE)
    except ExcitationError as exc:
        raise PilotError(str(exc)) from exc
    mode = Mode.EXCITATION if on_board else Mode.OPEN_LOOP
    record = load_run(
        db_path,
        output="position_mm",
        run_id=run_id,
        board=options.board,
        split_at_gaps=True,
        mode=mode,
        skip_ticks=0 if on_board else _pressurise_ticks(params),
    )
    halves = []
    for segment in record.segments:
        check_inside_stroke(segment.y, limits, IDENT_PILOT_STOP_MARGIN_MM)
        halves += half_period_rates(
            segment.y,
            segment.u,
            record.ts_s,
            steady_fraction=IDENT_PILOT_STEADY_FRACTION,
            min_samples=IDENT_PILOT_MIN_SAMPLES,
        )
    lo, hi = IDENT_SQUARE_BURSTS["half_period_s"]
    rates = pilot_rates(
        halves,
        extend_time_s=(lo + hi) / 2.0,
        min_rate_mm_s=IDENT_PILOT_MIN_RATE_MM_S,
        ratio_range=IDENT_PILOT_RATIO_RANGE,
        min_halves=IDENT_PILOT_MIN_HALVES,
    )
    source = f"{db_path}#run{run_id}/board0x{options.board:02X}"
    summary = {**rates.summary(), "run": source, "run_at_ratio": ratio}
    return BalancedDuty(rates.retract_ratio, source, summary)


async def acquire(
    options: IdentifyOptions, client: BoardClient, out_dir: Path, progress: Progress | None = None
) -> Acquisition:
    """Run the board's estimation and validation excitations for ``options.model`` into
    ``out_dir/ident.db`` (two runs, one command; for position without a given retract ratio a pilot run
    before them) and load both records."""
    spec = MODELS[options.model or ""]
    db_path = out_dir / RUN_DB
    if db_path.exists():
        raise UsageError(f"{db_path} already exists: choose another --out folder")
    hands = EmulatorHands(client, options.board) if await client.fixture_present() else OperatorHands()
    executor = PlanExecutor(client, options.board, hands)
    balance: BalancedDuty | None = None
    if options.model == "position":
        balance = (
            BalancedDuty(options.retract_ratio, RETRACT_RATIO_GIVEN)
            if options.retract_ratio is not None
            else await run_pilot(options, executor, db_path, progress)
        )
    plans = excitation_plans(options, balance.retract_ratio if balance is not None else None)
    run_ids = []
    for plan, role in ((plans.estimation, "estimation"), (plans.validation, "validation")):
        run_id, _ = await run_checked(executor, plan, role, db_path, options, progress, burst_advice(balance))
        run_ids.append(run_id)
    # the plans end holding the start position; the board is left idle, as it was found, so that the next
    # step of docs/design.md (design --apply, calibrate: both refuse a board that runs a mode) can take it
    await client.write(options.board, {reg.MODE: int(Mode.IDLE)})
    estimation, validation = (
        load_run(
            db_path,
            output=spec["output"],
            run_id=run_id,
            board=options.board,
            split_at_gaps=options.split_at_gaps,
            mode=plans.mode,
            skip_ticks=plans.skip_ticks,
        )
        for run_id in run_ids
    )
    return Acquisition(estimation, validation, db_path, tuple(run_ids), balance)


@dataclass(frozen=True)
class CsvRows:
    """Which rows of a CSV are fitted, why, and whether its pieces are fitted apart."""

    where: tuple[RowFilter, ...]
    split_at_gaps: bool
    reason: str = ""

    def line(self) -> str:
        if not self.where:
            return "rows: every row of the CSV"
        shown = " and ".join(str(f) for f in self.where)
        pieces = ", pieces between gaps fitted apart" if self.split_at_gaps else ""
        return f"rows: {shown}{pieces}" + (f" ({self.reason})" if self.reason else "")


def csv_rows(options: IdentifyOptions) -> CsvRows:
    """The rows of the options' CSV to fit: ``--where`` when given, every row with ``--all-rows``; else, on
    the bench's own export of a run (its columns: board, tick, mode, pwm...), the rows in the excitation
    mode, pieces fitted apart: an identification run's record also holds the holds, pilot pulses and
    returns between its bursts, in other modes, which an ARX model of the excitation does not follow."""
    assert options.from_csv is not None
    if options.where:
        try:
            filters = tuple(RowFilter.parse(text) for text in options.where)
        except DataError as exc:
            raise UsageError(str(exc)) from None
        return CsvRows(filters, options.split_at_gaps)
    if options.all_rows:
        return CsvRows((), options.split_at_gaps)
    header = read_header(options.from_csv)
    if not set(header) >= BENCH_EXPORT_COLUMNS:
        return CsvRows((), options.split_at_gaps)
    modes = read_columns(options.from_csv, ["mode"])["mode"]
    excitation = float(Mode.EXCITATION)
    if not (modes == excitation).any() or (modes == excitation).all():
        return CsvRows((), options.split_at_gaps)
    kept = int((modes == excitation).sum())
    reason = (
        f"the bench's export of a run: {kept} of {modes.size} rows are in its excitation mode "
        f"({Mode.EXCITATION.name.lower()}), the rest holds and returns between bursts; --where or "
        "--all-rows for others"
    )
    return CsvRows((RowFilter("mode", "=", excitation),), True, reason)


def load_csv_record(options: IdentifyOptions, rows: CsvRows | None = None) -> IdentData:
    """The CSV record the options name (see :func:`bench.workflows.loaders.load_csv`), its rows as
    :func:`csv_rows` chooses them."""
    assert options.from_csv is not None and options.ts_s is not None
    assert options.input_column is not None and options.output_column is not None
    rows = rows if rows is not None else csv_rows(options)
    return load_csv(
        options.from_csv,
        input_column=options.input_column,
        output_column=options.output_column,
        ts_s=options.ts_s,
        time_column=options.time_column,
        split_at_gaps=rows.split_at_gaps,
        time_tolerance=IDENT_TIME_TOLERANCE,
        where=rows.where,
    )


def fit_advice(identification: Identification, options: IdentifyOptions) -> list[str]:
    """What to try when a fit is poor: the treatments, the grid, the record."""
    advice = []
    if options.detrend is not None:
        others = ", ".join(d for d in IDENT_DETRENDS if d != options.detrend)
        advice.append(f"try another operating-point removal (--detrend {others}; for a CSV, leave it out)")
    advice.append("try a wider grid (--structures 1-1-1..4-4-2)")
    if len(identification.data.segments) > 1:
        advice.append("check the record's pieces between gaps: each must be long enough to fit")
    else:
        advice.append("give --split-at-gaps if the record has lost samples")
    advice.append(
        "check that --input/--output/--ts name the excitation, its response and the sample time, and that "
        "the record holds only the excitation (a record that also holds closed-loop holds, or sits at a stop "
        "or in the valves' dead zone, is not what an ARX model of the input follows)"
    )
    return advice


def fit(
    options: IdentifyOptions,
    data: IdentData,
    out_dir: Path,
    validation: IdentData | None = None,
    balance: BalancedDuty | None = None,
    rows: CsvRows | None = None,
) -> IdentifyResult:
    """Fit the options' ARX grid to ``data`` (validated on ``validation`` when it is a separate run),
    select, write ``model.json`` and the report into ``out_dir``.

    Without a ``detrend`` a CSV's operating-point removal is chosen by the validation fit
    (:func:`bench.identify.pipeline.identify_choosing_detrend`). A model whose validation fit is below
    IDENT_MIN_FIT_PCT is refused (DataError, saying what to try) and nothing is written; below
    IDENT_POOR_FIT_PCT the result carries that advice."""
    common: dict[str, Any] = {
        "estimation_fraction": options.estimation_fraction,
        "criterion": options.select,
        "validation": validation,
    }
    structures = parse_structures(options.structures)
    choice: DetrendChoice | None = None
    if options.detrend is None and options.from_csv is not None:
        result, choice = identify_choosing_detrend(
            data,
            structures,
            csv_detrends(data.output_name),
            margin_pct=IDENT_DETREND_MARGIN_PCT,
            **common,
        )
    else:
        detrend = options.detrend if options.detrend is not None else MODELS[options.model or ""]["detrend"]
        result = identify(data, structures, detrend=detrend, **common)
    fit_pct = float(result.chosen.fit_pct)
    advice: list[str] = []
    if not fit_pct >= IDENT_POOR_FIT_PCT:
        advice = fit_advice(result, options)
    if not fit_pct >= IDENT_MIN_FIT_PCT:
        tried = f"({choice.line()})" if choice is not None else f"(detrend {result.detrend})"
        raise DataError(
            f"no usable model: the best validation fit is {fit_pct:.2f} % {tried}, worse than the output's "
            "mean; nothing was written. " + "; ".join(advice)
        )
    model = result.model_file(kind=options.model)
    if balance is not None:
        model = dataclasses.replace(model, extra={**model.extra, **balance.model_keys()})
    if choice is not None:
        model = dataclasses.replace(model, extra={**model.extra, "detrend_fits": choice.fits})
    if rows is not None:
        filters = [str(f) for f in rows.where]
        model = dataclasses.replace(model, extra={**model.extra, "csv_rows": filters})
    model_json = save_model(out_dir / MODEL_JSON, model)
    title = f"Identification of the {options.model} model" if options.model else "Identification"
    lines = balance.lines() if balance is not None else []
    if rows is not None:
        lines.append(f"- {rows.line()}")
    if choice is not None:
        lines.append(f"- {choice.line()}")
    lines += [f"- poor fit: {item}" for item in advice]
    report = write_report(out_dir, result, kind=options.model, title=title, excitation=lines)
    return IdentifyResult(
        result, model, model_json, report, options.select, balance, choice, tuple(advice), rows
    )


def output_dir(options: IdentifyOptions) -> Path:
    """Where the identification writes: ``out``, else a new folder named after the source."""
    if options.out is not None:
        return options.out
    if options.from_csv is not None:
        return options.from_csv.with_name(f"{options.from_csv.stem}-identify")
    return Path(f"identify-{options.model}-{_stamp()}")


async def run_identification(options: IdentifyOptions, progress: Progress | None = None) -> IdentifyResult:
    """The whole command: check the options, fit the CSV or acquire on the board (opening the options'
    session), fit, write."""
    check_options(options)
    out_dir = output_dir(options)
    rows: CsvRows | None = None
    if options.from_csv is not None:
        rows = csv_rows(options)
        data, validation, balance = load_csv_record(options, rows), None, None
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        async with open_session(options.session) as session:
            acquisition = await acquire(options, session.client, out_dir, progress)
        data, validation, balance = acquisition.estimation, acquisition.validation, acquisition.balance
    out_dir.mkdir(parents=True, exist_ok=True)
    return fit(options, data, out_dir, validation, balance, rows)
