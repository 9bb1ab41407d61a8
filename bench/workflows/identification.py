"""``pneumo-bench identify`` as a library call: pilot, acquire, fit.

On a board it runs two excitations in one command, an estimation run and a separate validation run
(balanced +-255 square-wave bursts with the rod free for position, from the board's own generator with
SQUARE_HIGH_TICKS by default, ``excitation="host"`` for host-scheduled PWM_OPEN_LOOP writes; PRBS with the rod
clamped for force; the clamp through the fixture on the emulator, by the operator on hardware), logs both into
``ident.db`` in the output folder, then fits. For position a short pilot run comes first (its own run in
``ident.db``): a symmetric +-255 square wave whose full-speed extend and retract rates give the balanced
duty's retract ratio (a given ``retract_ratio`` skips it). A CSV record is fitted without a board. Output:
``model.json``, ``report.md`` and its figures (:mod:`bench.report.identification`).

:func:`run_identification` does the whole command from an :class:`IdentifyOptions`; :func:`run_pilot`,
:func:`acquire` and :func:`fit` are its steps, each usable alone (the first two on an open client).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from bench.client import BoardClient
from bench.errors import UsageError
from bench.experiments import registers as reg
from bench.experiments.catalog import KINDS
from bench.experiments.executor import PlanExecutor
from bench.experiments.hands import EmulatorHands, OperatorHands
from bench.experiments.ident_plans import balanced_square_plan, board_square_plan, pilot_square_plan
from bench.experiments.params import check_params
from bench.experiments.plan import Plan
from bench.identify.data import IdentData
from bench.identify.errors import DataError
from bench.identify.model_file import ModelFile
from bench.identify.options import IDENT_DETRENDS, Criterion
from bench.identify.pilot_rates import check_inside_stroke, half_period_rates, pilot_rates
from bench.identify.pipeline import DetrendChoice, Identification, identify, identify_choosing_detrend
from bench.identify.structures import parse_structures
from bench.report.identification import write_report
from bench.workflows.loaders import load_csv, load_run
from bench.workflows.model_files import save_model
from bench.workflows.session import SessionOptions, open_session, plant_settings
from protocol.constants import DEFAULT_ACTUATOR_ADDRESS, Mode

IDENT_TIME_TOLERANCE: float = 0.5
"""A CSV time column step longer than (1 + this) Ts is a gap; shorter than (1 - this) Ts is an error."""

IDENT_ESTIMATION_FRACTION: float = 0.5
"""First part of a record used for estimation; the rest is reserved for validation (Section 2)."""

IDENT_DEFAULT_STRUCTURES: str = "2-2-1..3-3-1"
"""ARX grid tried by default (the paper: 2-2-1 up to 3-3-1)."""

IDENT_DEFAULT_CSV_DETREND: str = "chosen by the validation fit"
"""Operating-point removal for a CSV record when none is given: each treatment is tried and the
one whose model follows the validation data best is kept (:func:`csv_detrends`; a CSV's record may be a PRBS
around an operating point, a record from rest or a position record with its extend/retract asymmetry: its
statistics cannot tell which, the validation data can)."""

IDENT_DETREND_MARGIN_PCT: float = 1.0
"""A CSV's operating-point removal departs from the output's usual one only for a validation fit better by
more than this (percentage points): two treatments that fit alike give the usual model."""


IDENT_CSV_DETREND_ORDER: tuple[str, ...] = ("bias", "mean", "initial", "none")
"""After the usual one, the order a CSV's treatments are preferred in: the most general first (an input
bias estimated with the model absorbs an offset of either signal)."""


def csv_detrends(output: str) -> tuple[str, ...]:
    """The treatments a CSV record's is chosen from, the usual one for its output first (a position record:
    an input bias; a force record or another output: the means), then the others."""
    usual = IDENT_POSITION_DETREND if output == MODELS["position"]["output"] else IDENT_FORCE_DETREND
    return (usual, *(d for d in IDENT_CSV_DETREND_ORDER if d != usual))


IDENT_MIN_FIT_PCT: float = 0.0
"""A model whose validation fit (eq 5) is below this follows the data worse than the output's mean: refused,
with what to try."""

IDENT_POOR_FIT_PCT: float = 50.0
"""Below this validation fit the result is kept but said to be poor, with what to try."""

IDENT_POSITION_DETREND: str = "bias"
"""Position record: an input bias is estimated with each model (its rest position and the extend/retract
asymmetry are not known beforehand)."""

IDENT_FORCE_DETREND: str = "mean"
"""Force record: PRBS around an operating point; the means of PWM and force are removed."""

IDENT_SQUARE_BURSTS: Mapping[str, Any] = {
    "start_mm": 100.0,
    "amplitude_pwm": 255,
    "half_period_s": (0.25, 0.45),
    "retract_ratio": 1.227,
    "periods_per_burst": 5,
    "bursts": 6,
    "settle_s": 2.0,
    "warmup_periods": 1,
}
"""Position: the paper's square wave of +-255 ("the signal amplitude is set to 255 and -255", Section 2)
with the rod free, in bursts from mid stroke. Each period extends for T_e drawn uniformly from
half_period_s (once per burst on the board's generator, every period on the host-scheduled fallback) and
retracts retract_ratio x T_e: the rod extends faster than it retracts (166 against 142 mm/s on the default
plant, the area ratio). retract_ratio is measured by the pilot run before the estimation run (IDENT_PILOT,
``bench/identify/pilot_rates.py``; a given retract ratio replaces it); the 1.227 here is only the nominal one
(the default plant's zero-drift ratio from scripts/calibrate_plant.py) that sizes bursts for ``duration_s``
(a residual drift only moves the rod within a burst, which the hold between bursts undoes)."""

IDENT_PILOT: Mapping[str, Any] = {
    "start_mm": 100.0,
    "amplitude_pwm": 255,
    "half_period_s": 0.3,
    "periods": 3,
    "settle_s": 2.0,
}
"""Position pilot run (before the estimation run, unless a retract ratio is given): a symmetric square wave
of +-amplitude_pwm, ``periods`` periods of two half_period_s halves from start_mm, on the same generator as
the excitation, the rod brought back in position mode after. From the excitation's own start_mm: the reversal
lags depend on the chamber volumes (from 80 mm the default plant's ratio came out 1.211, from 100 mm 1.228).
0.3 s reaches full speed (the transient is over in about 0.1 s; 0.25 s gave 1.204) and, on the default plant,
moves 50 mm out, 43 mm back: the rod drifts 7 mm a period and stays within 100..170 mm (0.4 s reached
192 mm). A plant with a 10 mm rod (99 mm/s retracting) reaches 197 mm and is refused
(IDENT_PILOT_STOP_MARGIN_MM): give the retract ratio there."""

IDENT_PILOT_STEADY_FRACTION: float = 0.5
"""Pilot: each half period's rate is the slope over its last half (the first part is the reversal)."""

IDENT_PILOT_MIN_HALVES: int = 2
"""Pilot: half periods of each sign needed (their medians are the rates and lags)."""

IDENT_PILOT_MIN_SAMPLES: int = 5
"""Pilot: samples a half period's steady part needs for its slope."""

IDENT_PILOT_MIN_RATE_MM_S: float = 5.0
"""Pilot: a full-duty rate below this (or of the wrong sign) is no motion, an error."""

IDENT_PILOT_RATIO_RANGE: tuple[float, float] = (0.5, 2.0)
"""Pilot: the measured retract ratio is clamped to this range (a cylinder's area ratio with its lags stays
well inside it; the default plant's is 1.227); a clamped ratio is said in the output and model.json."""

IDENT_PILOT_STOP_MARGIN_MM: float = 5.0
"""Pilot: a rod within this of an end of the stroke reached a stop; the pilot is refused."""

IDENT_POSITION_EXCITATIONS: tuple[str, ...] = ("board", "host")
"""Who times the position square wave (the first is the default): the board's generator with
SQUARE_HIGH_TICKS, one period per burst (``board_square_plan``), or the host writing PWM_OPEN_LOOP at each
switching tick, a new period every period (``balanced_square_plan``, the fallback for firmware without
SQUARE_HIGH_TICKS)."""

IDENT_VALIDATION_SEED_OFFSET: int = 1000
"""The position validation run draws its half periods from seeds this far from the estimation run's (a
separate excitation, recorded in the same command)."""

IDENT_SQUARE_SEED: int = 1
"""Seed of the estimation run's half periods (burst i uses seed + i)."""

IDENT_PRBS_PARAMS: Mapping[str, Any] = {
    "clamp_mm": 100.0,
    "seed": 0x1AC,
    "bits": 10,
    "hold_ticks": 5,
    "amplitude_pwm": 20,
    "offset_pwm": 65,
    "duration_s": 20.0,
}
"""Force estimation run: PRBS 65 +- 20 PWM with the rod clamped (``ident_prbs``). Both levels stay above the
valves' dead zone (41 counts, docs/plant.md) with a margin of 4 counts: at 60 +- 20 the low level 40 never
opened the valve, a clipping no linear model follows (validation fit 89 % instead of 93 %). 20 s: the 0.84 N
force quantisation needs the data (10 s fit the linear plant's eq 7 to only 84 %)."""

IDENT_PRBS_VALIDATION: Mapping[str, Any] = {"seed": 0x0B5, "bits": 9}
"""Force validation run: the same PRBS levels and bit hold from another register length and seed, a
different m-sequence (not a cyclic shift of the estimation run's), recorded in the same command after the
estimation run."""

MODELS: Mapping[str, Mapping[str, str]] = {
    "position": {"output": "position_mm", "detrend": IDENT_POSITION_DETREND, "kind": "ident_board_square"},
    "force": {"output": "force_n", "detrend": IDENT_FORCE_DETREND, "kind": "ident_prbs"},
}
"""The models a board identifies: the output fitted, the default operating-point removal, the run kind."""

RUN_DB = "ident.db"
MODEL_JSON = "model.json"

RETRACT_RATIO_GIVEN = "--retract-ratio"
"""model.json's ``retract_ratio_source`` for a ratio given rather than measured (the flag that gives it)."""

Progress = Callable[[str, int, int], None]
"""Acquisition progress: called with (run role: ``pilot``, ``estimation`` or ``validation``, plan ticks done,
plan ticks in all) as device time advances."""


@dataclass(frozen=True)
class IdentifyOptions:
    """Everything ``pneumo-bench identify`` is told.

    The source: a board (``model`` position or force, through ``session``; ``board`` its address) or a CSV
    file (``from_csv`` with ``input_column``, ``output_column``, ``ts_s`` and optionally ``time_column``;
    ``model`` then only puts the paper's model beside the result). The fit: the ARX grid ``structures``,
    the criterion ``select``, the operating-point removal ``detrend`` (None: the model's default on a
    board, chosen by the validation fit for a CSV), ``estimation_fraction`` (CSV only), ``split_at_gaps``.
    On a board: ``duration_s`` of each run, ``excitation`` (position: ``board`` or ``host``),
    ``retract_ratio`` (skips the pilot), ``registers`` (engineering values by name, written before each run
    after the plant's own settings, e.g. ``{"FORCE_LIMIT": 0}`` for a cylinder stronger than its limit).
    ``out``:
    the output folder (None: a new ``identify-<model>-<time>`` folder, or ``<csv>-identify`` beside the
    CSV).
    """

    model: str | None = None
    from_csv: Path | None = None
    input_column: str | None = None
    output_column: str | None = None
    ts_s: float | None = None
    time_column: str | None = None
    structures: str = IDENT_DEFAULT_STRUCTURES
    select: Criterion = Criterion.FPE
    estimation_fraction: float = IDENT_ESTIMATION_FRACTION
    detrend: str | None = None
    split_at_gaps: bool = False
    duration_s: float | None = None
    excitation: str = IDENT_POSITION_EXCITATIONS[0]
    retract_ratio: float | None = None
    registers: Mapping[str, float] = field(default_factory=dict)
    out: Path | None = None
    board: int = DEFAULT_ACTUATOR_ADDRESS
    session: SessionOptions = field(default_factory=SessionOptions)

    def run_registers(self) -> dict[str, float]:
        """What each run writes before it starts: the plant's settings, then the options' registers."""
        return {**plant_settings(self.session), **self.registers}

    @property
    def on_board_generator(self) -> bool:
        """True when the board's own generator times the position square wave."""
        return self.excitation == IDENT_POSITION_EXCITATIONS[0]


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
            f"zero drift at T_e = {pilot['extend_time_s']:g} s: {pilot['measured_ratio']:.4g}",
        ]
        if pilot["clamped"]:
            lo, hi = IDENT_PILOT_RATIO_RANGE
            lines.append(f"- WARNING: the measured ratio was clamped to {lo:g}..{hi:g}")
        return lines


@dataclass(frozen=True)
class ExcitationPlans:
    """The estimation and validation plans of one identification and the board mode whose samples are
    kept (the excitation's)."""

    estimation: Plan
    validation: Plan
    mode: int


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
        if "paper_poles" in extra:
            summary["paper_equation"] = extra["paper_equation"]
            summary["paper_poles"] = extra["paper_poles"]
        return summary


def _stamp() -> str:
    return datetime.now(UTC).strftime("%Y%m%d-%H%M%S")


def mean_burst_s() -> float:
    """Mean length of one position burst, s: periods x (1 + retract ratio) x mean half period."""
    lo, hi = IDENT_SQUARE_BURSTS["half_period_s"]
    ratio = float(IDENT_SQUARE_BURSTS["retract_ratio"])
    return int(IDENT_SQUARE_BURSTS["periods_per_burst"]) * (1.0 + ratio) * (lo + hi) / 2.0


def check_options(options: IdentifyOptions) -> None:
    """Refuse, before anything runs, options that cannot work together (UsageError)."""
    parse_structures(options.structures)  # a bad grid fails before anything runs
    if options.from_csv is not None:
        missing = [
            flag
            for flag, value in (
                ("--input", options.input_column),
                ("--output", options.output_column),
                ("--ts", options.ts_s),
            )
            if value is None
        ]
        if missing:
            raise UsageError(f"--from-csv needs {', '.join(missing)}")
        if options.session.port is not None:
            raise UsageError("--from-csv and --port exclude each other: fit a file or run a board")
    elif options.model is None:
        raise UsageError("say which model to identify on the board: --model position|force (or --from-csv)")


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
        return ExcitationPlans(estimation, validation, int(kept))
    spec = MODELS.get(options.model or "")
    if spec is None:
        raise UsageError(
            f"no identification of a {options.model!r} model: expected one of {', '.join(MODELS)}"
        )
    kind_def = KINDS[spec["kind"]]
    plans = []
    for extra in ({}, IDENT_PRBS_VALIDATION):
        given = {**IDENT_PRBS_PARAMS, **extra}
        if options.duration_s is not None:
            given["duration_s"] = options.duration_s
        params, _ = check_params(kind_def.params, given, prefix="")
        kind_def.check(params)
        plans.append(kind_def.build(params))
    return ExcitationPlans(plans[0], plans[1], int(Mode.EXCITATION))


def _role_progress(progress: Progress | None, role: str) -> Callable[[int, int], None] | None:
    return None if progress is None else functools.partial(progress, role)


async def run_pilot(
    options: IdentifyOptions, executor: PlanExecutor, db_path: Path, progress: Progress | None = None
) -> BalancedDuty:
    """The position pilot run (IDENT_PILOT, its own run in ``db_path``) and the retract ratio it measures.
    A pilot that shows no motion or reaches a stop raises :class:`bench.identify.pilot_rates.PilotError`
    (a device error, exit 1)."""
    on_board = options.on_board_generator
    plan = pilot_square_plan(**IDENT_PILOT, on_board=on_board)
    outcome = await executor.run(
        plan,
        db_path=db_path,
        experiment=plan.kind,
        registers=options.run_registers(),
        extra_metadata={"purpose": "identification of the position model (pilot run: retract ratio)"},
        progress=_role_progress(progress, "pilot"),
    )
    mode = Mode.EXCITATION if on_board else Mode.OPEN_LOOP
    record = load_run(
        db_path,
        output="position_mm",
        run_id=outcome.run_id,
        board=options.board,
        split_at_gaps=True,
        mode=mode,
    )
    halves = []
    for segment in record.segments:
        check_inside_stroke(
            segment.y, reg.engineering_range(reg.POSITION_SETPOINT), IDENT_PILOT_STOP_MARGIN_MM
        )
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
    source = f"{db_path}#run{outcome.run_id}/board0x{options.board:02X}"
    return BalancedDuty(rates.retract_ratio, source, {**rates.summary(), "run": source})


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
        outcome = await executor.run(
            plan,
            db_path=db_path,
            experiment=plan.kind,
            registers=options.run_registers(),
            extra_metadata={"purpose": f"identification of the {options.model} model ({role} run)"},
            progress=_role_progress(progress, role),
        )
        run_ids.append(outcome.run_id)
    estimation, validation = (
        load_run(
            db_path,
            output=spec["output"],
            run_id=run_id,
            board=options.board,
            split_at_gaps=options.split_at_gaps,
            mode=plans.mode,
        )
        for run_id in run_ids
    )
    return Acquisition(estimation, validation, db_path, tuple(run_ids), balance)


def load_csv_record(options: IdentifyOptions) -> IdentData:
    """The CSV record the options name (see :func:`bench.workflows.loaders.load_csv`)."""
    assert options.from_csv is not None and options.ts_s is not None
    assert options.input_column is not None and options.output_column is not None
    return load_csv(
        options.from_csv,
        input_column=options.input_column,
        output_column=options.output_column,
        ts_s=options.ts_s,
        time_column=options.time_column,
        split_at_gaps=options.split_at_gaps,
        time_tolerance=IDENT_TIME_TOLERANCE,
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
    model_json = save_model(out_dir / MODEL_JSON, model)
    title = f"Identification of the {options.model} model" if options.model else "Identification"
    lines = balance.lines() if balance is not None else []
    if choice is not None:
        lines.append(f"- {choice.line()}")
    lines += [f"- poor fit: {item}" for item in advice]
    report = write_report(out_dir, result, kind=options.model, title=title, excitation=lines)
    return IdentifyResult(result, model, model_json, report, options.select, balance, choice, tuple(advice))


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
    if options.from_csv is not None:
        data, validation, balance = load_csv_record(options), None, None
    else:
        out_dir.mkdir(parents=True, exist_ok=True)
        async with open_session(options.session) as session:
            acquisition = await acquire(options, session.client, out_dir, progress)
        data, validation, balance = acquisition.estimation, acquisition.validation, acquisition.balance
    out_dir.mkdir(parents=True, exist_ok=True)
    return fit(options, data, out_dir, validation, balance)
