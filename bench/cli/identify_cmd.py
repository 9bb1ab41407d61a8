"""``pneumo-bench identify``: excite the board (or read a CSV), fit the ARX grid, select, write the model.

    pneumo-bench identify --model position|force [--port URL] [--structures 2-2-1..3-3-1] [--out DIR]
    pneumo-bench identify --from-csv FILE --input COLUMN --output COLUMN --ts 0.01 [--out DIR]

On a board it runs two excitations in one command, an estimation run and a separate validation run (balanced
+-255 square-wave bursts with the rod free for position, from the board's own generator with
SQUARE_HIGH_TICKS by default, ``--excitation host`` for host-scheduled PWM_OPEN_LOOP writes; PRBS with the
rod clamped for force (``--clamp-mm``, default 30 mm); the clamp through the fixture on the emulator, by the
operator on hardware), logs both into ``ident.db`` in the output folder, then fits. For position a short
pilot run comes first (its own run in ``ident.db``): a symmetric +-255 square wave whose full-speed extend
and retract rates give the balanced duty's retract ratio (``--retract-ratio R`` skips it). Output:
``model.json``, ``report.md`` and its figures.

The work is :mod:`bench.workflows.identification`'s; this module turns the flags into its options and
prints the result.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from bench.cli.common import (
    EXIT_OK,
    add_board_argument,
    add_port_arguments,
    add_register_argument,
    json_text,
    note,
    register_values,
    run,
    session_options,
)
from bench.errors import UsageError

if TYPE_CHECKING:
    from bench.workflows.identification import IdentifyResult
    from bench.workflows.identify_settings import IdentifyOptions

NAME = "identify"
HELP = "identify ARX models of the board (or of a CSV record) and write model.json"

PROGRESS_STEP_PCT: int = 10
"""Off a terminal, acquisition progress is printed as a line every this many percent of each run."""

PROGRESS_REFRESH_S: float = 0.2
"""On a terminal, the progress line is redrawn at most this often."""


def register(subparsers: argparse._SubParsersAction) -> None:
    from bench.workflows.identify_settings import MODELS

    parser = subparsers.add_parser(NAME, help=HELP, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--model",
        choices=tuple(MODELS),
        help="which model: position (rod free) or force "
        "(rod clamped); with --from-csv it only puts the paper's model beside the result",
    )
    _add_csv_arguments(parser)
    _add_fit_arguments(parser)
    _add_board_run_arguments(parser)
    parser.add_argument(
        "--out",
        type=Path,
        help="output folder (default: a new identify-<model>-<time> folder; "
        "for --from-csv the folder <csv>-identify beside the CSV)",
    )
    add_register_argument(parser, "on a board: a register written before each run (e.g. FORCE_LIMIT=0)")
    parser.add_argument("--json", action="store_true", help="print the model file's summary as one JSON line")
    add_board_argument(parser)
    add_port_arguments(parser, default_speed="max")
    parser.set_defaults(func=_handler)


def _add_csv_arguments(parser: argparse.ArgumentParser) -> None:
    """Where the data comes from when it was logged elsewhere: the CSV, its columns and which rows count."""
    src = parser.add_argument_group("data logged elsewhere")
    src.add_argument(
        "--from-csv", metavar="FILE", type=Path, help="fit this CSV instead of running the board"
    )
    src.add_argument("--input", metavar="COLUMN", help="CSV column of the input (the PWM applied)")
    src.add_argument("--output", metavar="COLUMN", help="CSV column of the output (position or force)")
    src.add_argument("--ts", type=float, help="sample time of the CSV in s (e.g. 0.01)")
    src.add_argument(
        "--where",
        metavar="COLUMN=VALUE",
        action="append",
        default=[],
        help="fit only the rows where COLUMN has VALUE (or COLUMN!=VALUE; repeatable: all must hold); each "
        "stretch of such rows is fitted as a piece of its own. Default on the bench's own export of a run: "
        "mode=5, the excitation's rows, pieces between gaps apart",
    )
    src.add_argument(
        "--all-rows",
        action="store_true",
        help="fit every row of the CSV, also of the bench's own export",
    )
    src.add_argument(
        "--time-column",
        metavar="COLUMN",
        help="CSV time column for gap detection (default: 'tick' or 'time_s' when present)",
    )


def _add_fit_arguments(parser: argparse.ArgumentParser) -> None:
    """How the ARX models are fitted and chosen, for a board's runs and a CSV alike."""
    from bench.identify.options import IDENT_CRITERIA, IDENT_DETRENDS
    from bench.workflows.identify_settings import (
        IDENT_DEFAULT_CSV_DETREND,
        IDENT_DEFAULT_STRUCTURES,
        IDENT_ESTIMATION_FRACTION,
        IDENT_FORCE_DETREND,
        IDENT_POSITION_DETREND,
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


def _add_board_run_arguments(parser: argparse.ArgumentParser) -> None:
    """How the two runs (estimation, validation) are excited on a board: duration, square wave, clamp."""
    from bench.workflows.identify_settings import (
        IDENT_POSITION_EXCITATIONS,
        IDENT_PRBS_PARAMS,
        IDENT_SQUARE_BURSTS,
        mean_burst_s,
    )

    parser.add_argument(
        "--duration-s",
        type=float,
        help="excitation time of each of the two runs (estimation, then validation) on the board: "
        "position, the total of the square-wave bursts (default about "
        f"{IDENT_SQUARE_BURSTS['bursts'] * mean_burst_s():.0f} s); force, the PRBS "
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
        "--clamp-mm",
        type=float,
        metavar="MM",
        help="force: rod position where the rod is clamped for the PRBS runs, 0..200 mm (default "
        f"{float(IDENT_PRBS_PARAMS['clamp_mm']):g}: the paper campaign's; the force model's slow pole moves "
        "with the clamp, docs/plant.md)",
    )


def _ratio(text: str) -> float:
    """argparse type: a retract ratio within IDENT_PILOT_RATIO_RANGE."""
    from bench.workflows.identify_settings import IDENT_PILOT_RATIO_RANGE

    lo, hi = IDENT_PILOT_RATIO_RANGE
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not lo <= value <= hi:
        raise argparse.ArgumentTypeError(f"retract ratio {text} is outside {lo:g}..{hi:g}")
    return value


def identify_options(args: argparse.Namespace) -> IdentifyOptions:
    """The workflow's options from the command's flags."""
    from bench.identify.options import Criterion
    from bench.workflows.identify_settings import IdentifyOptions

    registers = register_values(args.registers)
    if registers and args.from_csv is not None:
        raise UsageError("--reg writes a board's registers; a CSV fit runs no board")
    if (args.where or args.all_rows) and args.from_csv is None:
        raise UsageError("--where and --all-rows choose rows of a CSV (--from-csv)")
    if args.where and args.all_rows:
        raise UsageError("--where keeps some rows, --all-rows every row: give one")
    return IdentifyOptions(
        model=args.model,
        from_csv=args.from_csv,
        input_column=args.input,
        output_column=args.output,
        ts_s=args.ts,
        time_column=args.time_column,
        structures=args.structures,
        select=Criterion(args.select),
        estimation_fraction=args.estimation_fraction,
        detrend=args.detrend,
        split_at_gaps=args.split_at_gaps,
        duration_s=args.duration_s,
        excitation=args.excitation,
        retract_ratio=args.retract_ratio,
        clamp_mm=args.clamp_mm,
        registers=registers,
        out=args.out,
        board=args.board,
        session=session_options(args),
        where=tuple(args.where),
        all_rows=args.all_rows,
    )


def _fmt_poles(pairs: list[list[float]]) -> str:
    return ", ".join(f"{re:.4f}" if im == 0.0 else f"{re:.4f}{im:+.4f}j" for re, im in pairs)


class ProgressPrinter:
    """Acquisition progress on stderr: one redrawn line on a terminal, a line every PROGRESS_STEP_PCT
    percent of each run otherwise."""

    def __init__(self) -> None:
        self.tty = sys.stderr.isatty()
        self._role = ""
        self._shown = -1
        self._drawn = 0.0

    def __call__(self, role: str, done: int, total: int) -> None:
        pct = 100 if total <= 0 else min(100, int(100 * done / total))
        if role != self._role:
            if self.tty and self._role:
                print(file=sys.stderr)
            self._role, self._shown = role, -1
        if self.tty:
            now = time.monotonic()
            if pct == 100 or now - self._drawn >= PROGRESS_REFRESH_S:
                self._drawn = now
                print(f"\ridentify: {role} run {pct:3d} %", end="", file=sys.stderr, flush=True)
            return
        step = pct // PROGRESS_STEP_PCT * PROGRESS_STEP_PCT
        if step > self._shown:
            self._shown = step
            print(f"identify: {role} run {step} %", file=sys.stderr, flush=True)

    def end(self) -> None:
        if self.tty and self._role:
            print(file=sys.stderr)


def print_result(result: IdentifyResult, as_json: bool) -> None:
    if as_json:
        print(json_text(result.summary()), flush=True)
        return
    chosen = result.identification.chosen
    extra = result.model.extra
    print(
        f"chosen {chosen.structure} by {result.criterion.value}: fit {chosen.fit_pct:.2f} % "
        f"(simulation), FPE {chosen.fpe:.6g}, {'stable' if chosen.stable else 'NOT stable'}"
    )
    print(f"poles: {_fmt_poles(extra['poles'])}")
    if result.rows is not None:
        print(result.rows.line())
    if result.detrend_choice is not None:
        print(result.detrend_choice.line())
    for item in result.advice:
        note(f"poor fit ({chosen.fit_pct:.2f} %): {item}")
    for line in result.balance.lines() if result.balance is not None else []:
        print(line.removeprefix("- "))
    if "paper_poles" in extra:
        print(f"poles of the paper's {extra['paper_equation']}: {_fmt_poles(extra['paper_poles'])}")
    print(f"wrote {result.model_json} and {result.report}")


async def _main(args: argparse.Namespace) -> int:
    from bench.workflows.identify_settings import check_options

    options = identify_options(args)
    check_options(options)  # a bad option is refused before the numerics are imported (seconds)
    from bench.workflows.identification import run_identification

    progress = ProgressPrinter()
    try:
        result = await run_identification(options, progress if options.from_csv is None else None)
    finally:
        progress.end()
    print_result(result, args.json)
    return EXIT_OK


def _handler(args: argparse.Namespace) -> int:
    return run(_main(args))
