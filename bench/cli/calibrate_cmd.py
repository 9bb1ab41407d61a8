"""``pneumo-bench calibrate``: measure the valves' opening threshold and static speed characteristic on a
board, derive the compensation registers, write them (unless ``--no-write``), save them in the board's
non-volatile store (unless ``--no-save``) and save the record.

    pneumo-bench calibrate [--port URL] [--board ADDR] [--model FILE] [--duties 45,50,60,255]
                           [--knee-command 180] [--write | --no-write] [--save | --no-save] [--json]
                           [--out FILE]

The rod must be free (no clamp, no load) and the supply on; everything stays inside the board's soft
limits (docs/calibration.md). The work is :mod:`bench.workflows.calibration`'s; this module turns the flags
into its options and prints the result. Progress goes to stderr, so that ``--json`` prints strict JSON only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.cli.common import (
    EXIT_OK,
    PROG,
    add_board_argument,
    add_port_arguments,
    json_text,
    run,
    session_options,
)
from protocol.constants import PWM_MAX
from protocol.registers import by_name

if TYPE_CHECKING:
    from bench.calibration.speed import StrokeMissed, StrokeSpeed
    from bench.workflows.calibration import CalibrateOptions, CalibrateResult, CalibrationProgress

NAME = "calibrate"
HELP = "measure the valves' dead zone and speed characteristic, write the compensation registers"


def register(subparsers: argparse._SubParsersAction) -> None:
    from bench.calibration.knee import DEFAULT_KNEE_COMMAND
    from bench.calibration.speed import DEFAULT_DUTY_OFFSETS

    parser = subparsers.add_parser(NAME, help=HELP, description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--model",
        type=Path,
        metavar="FILE",
        help="position model the knee is matched to: a model.json of 'identify --model position', or a "
        "TOML file with [gains.position] a, b (e.g. bench/campaigns/paper.toml); default: the paper's eq (6)",
    )
    parser.add_argument(
        "--duties",
        type=duties,
        metavar="LIST",
        help="duties (1..255, comma-separated) of the speed characteristic; those inside the measured dead "
        f"zone are skipped (default: the dead zone + {', '.join(map(str, DEFAULT_DUTY_OFFSETS))}, and 255)",
    )
    parser.add_argument(
        "--knee-command",
        type=knee_command,
        default=DEFAULT_KNEE_COMMAND,
        metavar="U",
        help="command u_k of the position-mode knee, 1..254 (default %(default)s); its duty is measured",
    )
    parser.add_argument(
        "--write",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="write the registers to the board and read them back (default: yes)",
    )
    parser.add_argument(
        "--save",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="with --write: save them in the board's non-volatile store, so that every reset and power-up "
        "restores them (default: yes; --no-save: they hold until the board's next reset)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        metavar="FILE",
        help="the record, .toml or .json (default: calibration-<board>-<time>.toml here)",
    )
    parser.add_argument("--json", action="store_true", help="print the record as JSON only")
    add_board_argument(parser)
    add_port_arguments(parser, default_speed="max")
    parser.set_defaults(func=_handler)


def duties(text: str) -> tuple[int, ...]:
    """argparse type: comma-separated duties 1..255."""
    try:
        values = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"duties must be whole numbers, e.g. 45,50,60,255; got {text!r}"
        ) from None
    if not values:
        raise argparse.ArgumentTypeError("give at least one duty")
    bad = [v for v in values if not 1 <= v <= PWM_MAX]
    if bad:
        raise argparse.ArgumentTypeError(f"duties must be 1..{PWM_MAX}, got {', '.join(map(str, bad))}")
    return values


def knee_command(text: str) -> int:
    """argparse type: the knee command 1..254 (the firmware needs 0 < u_k < 255)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a whole number: {text!r}") from None
    if not 0 < value < PWM_MAX:
        raise argparse.ArgumentTypeError(f"the knee command must be 1..{PWM_MAX - 1}, got {value}")
    return value


def calibrate_options(args: argparse.Namespace) -> CalibrateOptions:
    """The workflow's options from the command's flags."""
    from bench.workflows.calibration import CalibrateOptions

    return CalibrateOptions(
        board=args.board,
        model=args.model,
        duties=args.duties,
        knee_command_pwm=args.knee_command,
        write=args.write,
        save=args.save,
        out=args.out,
        session=session_options(args),
    )


def show_progress(step: CalibrationProgress) -> None:
    """One line per step on stderr."""
    count = f"{step.step}/{step.total}" if step.total else f"{step.step}" if step.step else ""
    print(f"{PROG} calibrate: {count + ' ' if count else ''}{step.detail}", file=sys.stderr, flush=True)


def _unit(name: str) -> str:
    unit = by_name(name).unit
    return f" {unit}" if unit in ("mm", "N", "PWM") else ""


def _speed(stroke: StrokeSpeed | StrokeMissed) -> str:
    from bench.calibration.speed import StrokeSpeed

    return f"{stroke.speed_mm_s:10.1f}" if isinstance(stroke, StrokeSpeed) else f"{'missed':>10}"


def result_lines(result: CalibrateResult) -> list[str]:
    """The human-readable report."""
    from bench.calibration.deadzone import DIRECTION_NAMES
    from bench.calibration.speed import StrokeSpeed

    cal = result.calibration
    low, high = cal.soft_limits_mm
    lines = [
        f"board 0x{cal.board:02X}: {cal.device_s:.1f} s of device time; the rod stayed within "
        f"{cal.travel_mm[0]:.1f} .. {cal.travel_mm[1]:.1f} mm (soft limits {low:g} .. {high:g} mm)",
        "dead zone: "
        + ", ".join(
            f"{DIRECTION_NAMES[dz.direction]} {dz.deadzone_pwm} (first opening duty {dz.first_open_pwm})"
            for dz in (cal.deadzone.extend, cal.deadzone.retract)
        )
        + f"; opening threshold used {cal.deadzone.threshold_pwm}",
        "speed (mm/s)   duty  extending  retracting      mean",
    ]
    for point in cal.speed.points:
        mean = point.mean_mm_s
        shown = f"{mean:10.1f}" if mean is not None else f"{'-':>10}"
        lines.append(f"{'':13}{point.duty_pwm:6d} {_speed(point.extend)}  {_speed(point.retract)}{shown}")
    if cal.speed.skipped_pwm:
        lines.append(f"  skipped (inside the dead zone): {', '.join(map(str, cal.speed.skipped_pwm))}")
    for point in cal.speed.points:
        for stroke in (point.extend, point.retract):
            if not isinstance(stroke, StrokeSpeed):
                lines.append(f"  {DIRECTION_NAMES[stroke.direction]} at {stroke.duty_pwm}: {stroke.reason}")
    knee = cal.knee
    model = cal.model
    where = (
        f"between duties {knee.bracket_pwm[0]} and {knee.bracket_pwm[1]}: {knee.duty_pwm_exact:.1f}"
        if knee.reached and knee.bracket_pwm is not None and knee.duty_pwm_exact is not None
        else "never reached: the fastest duty is slower; the knee goes to the largest duty allowed"
    )
    lines.append(
        f"knee: {model.source} moves {model.speed_gain_mm_s_per_pwm:.4f} mm/s per count, "
        f"{knee.target_speed_mm_s:.1f} mm/s at command {knee.command_pwm}; measured {where} -> {knee.pwm}"
    )
    lines.append(f"{'register':<24}{'before':>8}{'now':>8}")
    for name, value in cal.registers().items():
        before = cal.registers_before.get(name)
        lines.append(f"{name:<24}{'' if before is None else f'{before:g}':>8}{value:>8g}")
    kept = ", ".join(f"{k} {v:g}{_unit(k)}" for k, v in cal.left_unchanged().items())
    lines.append(f"left as they were (design choices, not measurements): {kept}")
    if result.written is not None:
        back = ", ".join(f"{k}={v:g}" for k, v in result.written.items())
        lines.append(f"wrote them to board 0x{cal.board:02X}, read back {back}")
        saved = result.saved
        if saved is None:
            lines.append("not saved (--no-save): they hold until the board's next reset")
        elif saved.stored:
            lines.append(
                f"saved in the board's non-volatile store (NV_SAVES {saved.saves}): every reset keeps them"
            )
        else:
            lines.append("the board has no non-volatile store: they hold until its next reset")
    else:
        lines.append("not written (--no-write): the file's [registers] table holds them")
    lines.append(f"saved {result.path}")
    return lines


def result_json(result: CalibrateResult) -> dict[str, Any]:
    """The record as ``--json`` prints it: the saved file's mapping, its path, what was read back."""
    body = dict(result.document)
    body["path"] = str(result.path)
    body["read_back"] = result.written
    body["nv_saves"] = None if result.saved is None else result.saved.saves
    return body


async def _main(args: argparse.Namespace) -> int:
    from bench.workflows.calibration import run_calibration

    result = await run_calibration(calibrate_options(args), progress=show_progress)
    if args.json:
        print(json_text(result_json(result)), flush=True)
    else:
        print("\n".join(result_lines(result)))
    return EXIT_OK


def _handler(args: argparse.Namespace) -> int:
    return run(_main(args))
