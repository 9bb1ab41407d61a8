"""``pneumo-bench identify``: excite the board (or read a CSV), fit the ARX grid, select, write the model.

    pneumo-bench identify --model position|force [--port URL] [--structures 2-2-1..3-3-1] [--out DIR]
    pneumo-bench identify --from-csv FILE --input COLUMN --output COLUMN --ts 0.01 [--out DIR]

On a board it runs two excitations in one command, an estimation run and a separate validation run
(balanced +-255 square-wave bursts with the rod free for position, from the board's own generator with
SQUARE_HIGH_TICKS by default, ``--excitation host`` for host-scheduled PWM_OPEN_LOOP writes; PRBS with the rod
clamped for force; the clamp through the fixture on the emulator, by the operator on hardware), logs both into
``ident.db`` in the output folder, then fits. For position a short pilot run comes first (its own run in
``ident.db``): a symmetric +-255 square wave whose full-speed extend and retract rates give the balanced
duty's retract ratio (``--retract-ratio R`` skips it). Output: ``model.json``, ``report.md`` and its figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING

from bench.cli.common import EXIT_OK, add_board_argument, add_port_arguments, connected, run
from bench.errors import UsageError
from bench.identify.options import IDENT_CRITERIA, IDENT_DETRENDS
from protocol.constants import Mode

IDENT_TIME_TOLERANCE: float = 0.5
"""A CSV time column step longer than (1 + this) Ts is a gap; shorter than (1 - this) Ts is an error."""

IDENT_ESTIMATION_FRACTION: float = 0.5
"""First part of a record used for estimation; the rest is reserved for validation (Section 2)."""

IDENT_DEFAULT_STRUCTURES: str = "2-2-1..3-3-1"
"""ARX grid tried by default (the paper: 2-2-1 up to 3-3-1)."""

IDENT_DEFAULT_CSV_DETREND: str = "mean"
"""Operating-point removal for ``identify --from-csv`` (MATLAB's ``detrend(data, 0)``)."""

IDENT_POSITION_DETREND: str = "bias"
"""Position record: an input bias is estimated with each model (its rest position and the extend/retract
asymmetry are not known beforehand)."""

IDENT_FORCE_DETREND: str = "mean"
"""Force record: PRBS around an operating point; the means of PWM and force are removed."""

IDENT_SQUARE_BURSTS: dict[str, object] = {
    "start_mm": 100.0,
    "amplitude_pwm": 255,
    "half_period_s": (0.25, 0.45),
    "retract_ratio": 1.227,
    "periods_per_burst": 5,
    "bursts": 6,
    "settle_s": 2.0,
    "warmup_periods": 1,
}
"""``identify --model position``: the paper's square wave of +-255 ("the signal amplitude is set to 255 and
-255", Section 2) with the rod free, in bursts from mid stroke. Each period extends for T_e drawn uniformly
from half_period_s (once per burst on the board's generator, every period on the host-scheduled fallback)
and retracts retract_ratio x T_e: the rod extends faster than it retracts (166 against
142 mm/s on the default plant, the area ratio). retract_ratio is measured by the pilot run before the
estimation run (IDENT_PILOT, ``bench/identify/pilot_rates.py``; ``--retract-ratio R`` gives it instead); the
1.227 here is only the nominal one (the default plant's zero-drift ratio from scripts/calibrate_plant.py)
that sizes bursts for ``--duration-s`` (a residual drift only moves the rod within a burst, which the hold
between bursts undoes)."""

IDENT_PILOT: dict[str, float] = {
    "start_mm": 100.0,
    "amplitude_pwm": 255,
    "half_period_s": 0.3,
    "periods": 3,
    "settle_s": 2.0,
}
"""``identify --model position`` pilot run (before the estimation run, unless ``--retract-ratio``): a
symmetric square wave of +-amplitude_pwm, ``periods`` periods of two half_period_s halves from start_mm,
on the same generator as the excitation, the rod brought back in position mode after. From the excitation's
own start_mm: the reversal lags depend on the chamber volumes (from 80 mm the default plant's ratio came out
1.211, from 100 mm 1.228). 0.3 s reaches full speed (the transient is over in about 0.1 s; 0.25 s gave
1.204) and, on the default plant, moves 50 mm out, 43 mm back: the rod drifts 7 mm a period and stays within
100..170 mm (0.4 s reached 192 mm). A plant with a 10 mm rod (99 mm/s retracting) reaches 197 mm and is
refused (IDENT_PILOT_STOP_MARGIN_MM): pass --retract-ratio there."""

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
"""Who times ``identify --model position``'s square wave (``--excitation``; the first is the default): the
board's generator with SQUARE_HIGH_TICKS, one period per burst (``board_square_plan``), or the host writing
PWM_OPEN_LOOP at each switching tick, a new period every period (``balanced_square_plan``, the fallback for
firmware without SQUARE_HIGH_TICKS)."""

IDENT_VALIDATION_SEED_OFFSET: int = 1000
"""The validation run of ``identify --model position`` draws its half periods from seeds this far from the
estimation run's (a separate excitation, recorded in the same command)."""

IDENT_SQUARE_SEED: int = 1
"""Seed of the estimation run's half periods (burst i uses seed + i)."""

IDENT_PRBS_PARAMS: dict[str, float] = {
    "clamp_mm": 100.0,
    "seed": 0x1AC,
    "bits": 10,
    "hold_ticks": 5,
    "amplitude_pwm": 20,
    "offset_pwm": 65,
    "duration_s": 20.0,
}
"""``identify --model force`` estimation run: PRBS 65 +- 20 PWM with the rod clamped (``ident_prbs``). Both
levels stay above the valves' dead zone (41 counts, docs/plant.md) with a margin of 4 counts: at 60 +- 20 the
low level 40 never opened the valve, a clipping no linear model follows (validation fit 89 % instead of
93 %). 20 s: the 0.84 N force quantisation needs the data (10 s fit the linear plant's eq 7 to only 84 %)."""

IDENT_PRBS_VALIDATION: dict[str, float] = {"seed": 0x0B5, "bits": 9}
"""``identify --model force`` validation run: the same PRBS levels and bit hold from another register length
and seed, a different m-sequence (not a cyclic shift of the estimation run's), recorded in the same
command after the estimation run."""

IDENT_LINEAR_PLANT_REGISTERS: dict[str, float] = {"FORCE_LIMIT": 0.0, "PWM_DEADZONE": 0.0}
"""Board settings for runs on the built-in emulator's linear plant (as campaigns/paper.toml's simulation
column): its eq (7) force output reaches hundreds of newtons with the rod free, so the force limit is off,
and it has no valve dead zone to compensate."""

if TYPE_CHECKING:
    from bench.experiments.executor import PlanExecutor
    from bench.experiments.plan import Plan
    from bench.identify.data import IdentData
    from bench.identify.pipeline import Identification

MODELS: dict[str, dict[str, str]] = {
    "position": {"output": "position_mm", "detrend": IDENT_POSITION_DETREND, "kind": "ident_board_square"},
    "force": {"output": "force_n", "detrend": IDENT_FORCE_DETREND, "kind": "ident_prbs"},
}
RUN_DB = "ident.db"
MODEL_JSON = "model.json"


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="identify ARX models of the board (or of a CSV record) and write model.json",
        description=__doc__.split("\n\n")[0],
    )
    parser.add_argument(
        "--model",
        choices=tuple(MODELS),
        help="which model: position (rod free) or force "
        "(rod clamped); with --from-csv it only puts the paper's model beside the result",
    )
    src = parser.add_argument_group("data logged elsewhere")
    src.add_argument(
        "--from-csv", metavar="FILE", type=Path, help="fit this CSV instead of running the board"
    )
    src.add_argument("--input", metavar="COLUMN", help="CSV column of the input (the PWM applied)")
    src.add_argument("--output", metavar="COLUMN", help="CSV column of the output (position or force)")
    src.add_argument("--ts", type=float, help="sample time of the CSV in s (e.g. 0.01)")
    src.add_argument(
        "--time-column",
        metavar="COLUMN",
        help="CSV time column for gap detection (default: 'tick' or 'time_s' when present)",
    )
    fit = parser.add_argument_group("fitting")
    fit.add_argument(
        "--structures",
        default=IDENT_DEFAULT_STRUCTURES,
        help="ARX grid, e.g. 2-2-1..3-3-1 or 2-2-1,3-3-1,4-4-1 (default %(default)s)",
    )
    fit.add_argument(
        "--select",
        choices=IDENT_CRITERIA,
        default=IDENT_CRITERIA[0],
        help="criterion that picks the model (default %(default)s)",
    )
    fit.add_argument(
        "--estimation-fraction",
        type=float,
        default=IDENT_ESTIMATION_FRACTION,
        help="--from-csv: first part of the record used for estimation, the rest validates (default "
        "%(default)s); on a board a separate validation run is recorded instead",
    )
    fit.add_argument(
        "--detrend",
        choices=IDENT_DETRENDS,
        help="operating point removed before fitting "
        f"(default: position {IDENT_POSITION_DETREND}, force {IDENT_FORCE_DETREND}, "
        f"CSV {IDENT_DEFAULT_CSV_DETREND})",
    )
    fit.add_argument(
        "--split-at-gaps",
        action="store_true",
        help="fit the pieces of a record with lost samples (never across a gap)",
    )
    parser.add_argument(
        "--duration-s",
        type=float,
        help="excitation time of each of the two runs (estimation, then validation) on the board: "
        "position, the total of the square-wave bursts (default about "
        f"{IDENT_SQUARE_BURSTS['bursts'] * _mean_burst_s():.0f} s); force, the PRBS "
        f"(default {IDENT_PRBS_PARAMS['duration_s']:g} s)",
    )
    parser.add_argument(
        "--excitation",
        choices=IDENT_POSITION_EXCITATIONS,
        default=IDENT_POSITION_EXCITATIONS[0],
        help="position: who times the +-255 square wave, the board's generator (SQUARE_HIGH_TICKS, exact "
        "ticks) or the host writing PWM_OPEN_LOOP (fallback for firmware without SQUARE_HIGH_TICKS; exact "
        "only in lockstep) (default %(default)s)",
    )
    parser.add_argument(
        "--retract-ratio",
        type=_ratio,
        metavar="R",
        help="position: retract for R x the extend time of each square-wave period, without the pilot run "
        "that otherwise measures it (the default plant's is about "
        f"{float(IDENT_SQUARE_BURSTS['retract_ratio']):g})",
    )
    parser.add_argument(
        "--out",
        type=Path,
        help="output folder (default: a new identify-<model>-<time> folder; "
        "for --from-csv the folder <csv>-identify beside the CSV)",
    )
    parser.add_argument("--json", action="store_true", help="print the model file's summary as one JSON line")
    add_board_argument(parser)
    add_port_arguments(parser, default_speed="max")
    parser.set_defaults(func=_handler)


def _ratio(text: str) -> float:
    """argparse type: a retract ratio within IDENT_PILOT_RATIO_RANGE."""
    lo, hi = IDENT_PILOT_RATIO_RANGE
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"retract ratio {text} is outside {lo:g}..{hi:g}")
    return value


def board_settings(args: argparse.Namespace) -> dict[str, float]:
    """Registers set before the run: only for the built-in emulator's linear plant (force limit off)."""
    if args.port is None and args.plant == "linear":
        return dict(IDENT_LINEAR_PLANT_REGISTERS)
    return {}


def _stamp() -> str:
    return datetime.now(UTC).strftime("%Y%m%d-%H%M%S")


def _mean_burst_s() -> float:
    """Mean length of one position burst, s: periods x (1 + retract ratio) x mean half period."""
    lo, hi = IDENT_SQUARE_BURSTS["half_period_s"]
    ratio = float(IDENT_SQUARE_BURSTS["retract_ratio"])
    return int(IDENT_SQUARE_BURSTS["periods_per_burst"]) * (1.0 + ratio) * (lo + hi) / 2.0


def _on_board(args: argparse.Namespace) -> bool:
    return getattr(args, "excitation", IDENT_POSITION_EXCITATIONS[0]) == "board"


def excitation_plans(args: argparse.Namespace, retract_ratio: float | None = None) -> tuple[Plan, Plan, int]:
    """(estimation plan, validation plan, board mode whose samples are kept) for ``args.model``.

    Position: balanced +-255 square-wave bursts, the validation run with other periods (seed
    IDENT_VALIDATION_SEED_OFFSET further on): from the board's generator, one period per burst,
    excitation mode kept (``--excitation board``, the default), or host-scheduled open-loop duties with a
    new period each period, open-loop mode kept (``--excitation host``). Force: the board's PRBS with the
    rod clamped, the validation run another m-sequence (IDENT_PRBS_VALIDATION). Both runs have the same
    length. ``retract_ratio`` (position) replaces IDENT_SQUARE_BURSTS's nominal one.
    """
    from bench.experiments.catalog import KINDS
    from bench.experiments.ident_plans import balanced_square_plan, board_square_plan
    from bench.experiments.params import check_params

    if args.model == "position":
        bursts = dict(IDENT_SQUARE_BURSTS)
        if args.duration_s is not None:
            bursts["bursts"] = max(1, round(args.duration_s / _mean_burst_s()))
        if retract_ratio is not None:
            bursts["retract_ratio"] = retract_ratio
        on_board = _on_board(args)
        build, kept = (
            (board_square_plan, Mode.EXCITATION) if on_board else (balanced_square_plan, Mode.OPEN_LOOP)
        )
        kind = "ident_board_square" if on_board else "ident_balanced_square"
        estimation = build(**bursts, seed=IDENT_SQUARE_SEED, kind=kind)
        validation = build(
            **bursts, seed=IDENT_SQUARE_SEED + IDENT_VALIDATION_SEED_OFFSET, kind=f"{kind}_val"
        )
        return estimation, validation, int(kept)
    kind = KINDS[MODELS[args.model]["kind"]]
    plans = []
    for extra in ({}, IDENT_PRBS_VALIDATION):
        given = {**IDENT_PRBS_PARAMS, **extra}
        if args.duration_s is not None:
            given["duration_s"] = args.duration_s
        params, _ = check_params(kind.params, given, prefix="")
        kind.check(params)
        plans.append(kind.build(params))
    return plans[0], plans[1], int(Mode.EXCITATION)


async def run_pilot(args: argparse.Namespace, executor: PlanExecutor, db_path: Path) -> dict[str, object]:
    """The position pilot run (IDENT_PILOT, its own run in ``db_path``) and the retract ratio it measures:
    ``{"retract_ratio", "source", "pilot": PilotRates.summary() + run}``. A pilot that shows no motion or
    reaches a stop raises :class:`PilotError` (exit 1)."""
    from bench.experiments import registers as reg
    from bench.experiments.ident_plans import pilot_square_plan
    from bench.identify.pilot_rates import check_inside_stroke, half_period_rates, pilot_rates
    from bench.workflows.loaders import load_run

    on_board = _on_board(args)
    plan = pilot_square_plan(**IDENT_PILOT, on_board=on_board)
    outcome = await executor.run(
        plan,
        db_path=db_path,
        experiment=plan.kind,
        registers=board_settings(args),
        extra_metadata={"purpose": "identification of the position model (pilot run: retract ratio)"},
    )
    mode = Mode.EXCITATION if on_board else Mode.OPEN_LOOP
    record = load_run(
        db_path, output="position_mm", run_id=outcome.run_id, board=args.board, split_at_gaps=True, mode=mode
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
    source = f"{db_path}#run{outcome.run_id}/board0x{args.board:02X}"
    return {
        "retract_ratio": rates.retract_ratio,
        "source": source,
        "pilot": {**rates.summary(), "run": source},
    }


async def acquire(args: argparse.Namespace, out_dir: Path) -> tuple[IdentData, IdentData, dict[str, object]]:
    """Run the board's estimation and validation excitations for ``args.model`` into
    ``out_dir/ident.db`` (two runs, one command; for position without ``--retract-ratio`` a pilot run
    before them); (estimation record, validation record, the excitation's retract ratio and where it came
    from, empty for force)."""
    from bench.experiments.executor import PlanExecutor
    from bench.experiments.hands import EmulatorHands, OperatorHands
    from bench.workflows.loaders import load_run

    spec = MODELS[args.model]
    db_path = out_dir / RUN_DB
    if db_path.exists():
        raise UsageError(f"{db_path} already exists: choose another --out folder")
    run_ids = []
    balance: dict[str, object] = {}
    async with connected(args) as (client, _handle):
        hands = EmulatorHands(client, args.board) if await client.fixture_present() else OperatorHands()
        executor = PlanExecutor(client, args.board, hands)
        if args.model == "position":
            given = getattr(args, "retract_ratio", None)
            balance = (
                {"retract_ratio": given, "source": "--retract-ratio"}
                if given is not None
                else await run_pilot(args, executor, db_path)
            )
        estimation, validation, mode = excitation_plans(args, balance.get("retract_ratio"))  # type: ignore[arg-type]
        for plan, role in ((estimation, "estimation"), (validation, "validation")):
            outcome = await executor.run(
                plan,
                db_path=db_path,
                experiment=plan.kind,
                registers=board_settings(args),
                extra_metadata={"purpose": f"identification of the {args.model} model ({role} run)"},
            )
            run_ids.append(outcome.run_id)
    records = tuple(
        load_run(
            db_path,
            output=spec["output"],
            run_id=run_id,
            board=args.board,
            split_at_gaps=args.split_at_gaps,
            mode=mode,
        )
        for run_id in run_ids
    )
    return records[0], records[1], balance


def _fit(
    args: argparse.Namespace,
    data: IdentData,
    detrend: str,
    out_dir: Path,
    validation: IdentData | None = None,
    balance: dict[str, object] | None = None,
) -> Identification:
    from bench.identify.options import Criterion
    from bench.identify.pipeline import identify
    from bench.identify.structures import parse_structures
    from bench.report.identification import write_report
    from bench.workflows.model_files import save_model

    result = identify(
        data,
        parse_structures(args.structures),
        detrend=detrend,
        estimation_fraction=args.estimation_fraction,
        criterion=Criterion(args.select),
        validation=validation,
    )
    model = result.model_file(kind=args.model)
    if balance:
        model = dataclasses.replace(model, extra={**model.extra, **_balance_keys(balance)})
    save_model(out_dir / MODEL_JSON, model)
    title = f"Identification of the {args.model} model" if args.model else "Identification"
    report = write_report(
        out_dir, result, kind=args.model, title=title, excitation=_balance_lines(balance or {})
    )
    summary = {
        "model_json": str(out_dir / MODEL_JSON),
        "report": str(report),
        "structure": str(result.chosen.structure),
        "fit_pct": result.chosen.fit_pct,
        "fpe": result.chosen.fpe,
        "stable": result.chosen.stable,
        "poles": model.extra["poles"],
        "picks": model.extra["picks"],
    }
    if balance:
        summary["retract_ratio"] = balance["retract_ratio"]
    if "paper_poles" in model.extra:
        summary["paper_equation"] = model.extra["paper_equation"]
        summary["paper_poles"] = model.extra["paper_poles"]
    if args.json:
        print(json.dumps(summary, sort_keys=True))
    else:
        print(
            f"chosen {result.chosen.structure} by {args.select}: fit {result.chosen.fit_pct:.2f} % "
            f"(simulation), FPE {result.chosen.fpe:.6g}, {'stable' if result.chosen.stable else 'NOT stable'}"
        )
        print(f"poles: {_fmt_poles(model.extra['poles'])}")
        for line in _balance_lines(balance or {}):
            print(line.removeprefix("- "))
        if "paper_poles" in model.extra:
            paper = model.extra["paper_equation"]
            print(f"poles of the paper's {paper}: {_fmt_poles(model.extra['paper_poles'])}")
        print(f"wrote {out_dir / MODEL_JSON} and {report}")
    return result


def _balance_keys(balance: dict[str, object]) -> dict[str, object]:
    """model.json's ``retract_ratio``, ``retract_ratio_source`` and (after a pilot run) ``pilot``."""
    keys = {"retract_ratio": balance["retract_ratio"], "retract_ratio_source": balance["source"]}
    if "pilot" in balance:
        keys["pilot"] = balance["pilot"]
    return keys


def _balance_lines(balance: dict[str, object]) -> list[str]:
    """The report's lines on the square wave's balanced duty (none for force or a CSV)."""
    if not balance:
        return []
    ratio = float(balance["retract_ratio"])  # type: ignore[arg-type]
    pilot = balance.get("pilot")
    if not isinstance(pilot, dict):
        return [f"- balanced duty: retract ratio T_r / T_e = {ratio:.4g}, given by --retract-ratio"]
    lines = [
        f"- balanced duty: retract ratio T_r / T_e = {ratio:.4g}, measured by the pilot run {pilot['run']}",
        f"- pilot: full-speed extend {pilot['extend_mm_s']:.4g} mm/s "
        f"(lag {pilot['extend_lag_s'] * 1e3:.0f} ms), retract {pilot['retract_mm_s']:.4g} mm/s "
        f"(lag {pilot['retract_lag_s'] * 1e3:.0f} ms), rate ratio {pilot['rate_ratio']:.4g}; "
        f"zero drift at T_e = {pilot['extend_time_s']:g} s: {pilot['measured_ratio']:.4g}",
    ]
    if pilot["clamped"]:
        lo, hi = IDENT_PILOT_RATIO_RANGE
        lines.append(f"- WARNING: the measured ratio was clamped to {lo:g}..{hi:g}")
    return lines


def _fmt_poles(pairs: list[list[float]]) -> str:
    return ", ".join(f"{re:.4f}" if im == 0.0 else f"{re:.4f}{im:+.4f}j" for re, im in pairs)


async def _main(args: argparse.Namespace) -> int:
    from bench.identify.structures import parse_structures

    parse_structures(args.structures)  # a bad grid fails before anything runs
    if args.from_csv is not None:
        missing = [
            flag
            for flag, value in (("--input", args.input), ("--output", args.output), ("--ts", args.ts))
            if value is None
        ]
        if missing:
            raise UsageError(f"--from-csv needs {', '.join(missing)}")
        if args.port is not None:
            raise UsageError("--from-csv and --port exclude each other: fit a file or run a board")
        from bench.workflows.loaders import load_csv

        out_dir = args.out or args.from_csv.with_name(f"{args.from_csv.stem}-identify")
        data = load_csv(
            args.from_csv,
            input_column=args.input,
            output_column=args.output,
            ts_s=args.ts,
            time_column=args.time_column,
            split_at_gaps=args.split_at_gaps,
            time_tolerance=IDENT_TIME_TOLERANCE,
        )
        detrend = args.detrend or IDENT_DEFAULT_CSV_DETREND
        validation = None
        balance: dict[str, object] = {}
    else:
        if args.model is None:
            raise UsageError(
                "say which model to identify on the board: --model position|force (or --from-csv)"
            )
        out_dir = args.out or Path(f"identify-{args.model}-{_stamp()}")
        out_dir.mkdir(parents=True, exist_ok=True)
        data, validation, balance = await acquire(args, out_dir)
        detrend = args.detrend or MODELS[args.model]["detrend"]
    out_dir.mkdir(parents=True, exist_ok=True)
    _fit(args, data, detrend, out_dir, validation, balance)
    return EXIT_OK


def _handler(args: argparse.Namespace) -> int:
    return run(_main(args))
