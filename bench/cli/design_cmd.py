"""``pneumo-bench design``: PFC-O gains and observer from a model file, checked, optionally applied.

    pneumo-bench design model.json --psi 0.95 --n 2 --observer-poles 0.05,0.04,0.001
                        [--bank position|force|compliance] [--law offset-free|paper] [--apply [--port URL]]

Without --n the paper's procedure picks n (search n = 1.. for the loop closest to psi). The design is
refused, with the reasons, when it is unstable (eq 22, 23) or its first move for the stated reference step
exceeds the PWM limit by more than the stated factor. --apply writes the bank to an idle board, reads it
back and saves it in the board's non-volatile store; --verify-step additionally runs a step on the board
with the gains it had before and with the new ones and puts both results in the design report; the board
is left with the new gains and its calibration, read back by name.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from bench.cli.common import (
    EXIT_OK,
    add_board_argument,
    add_port_arguments,
    json_text,
    run,
    session_options,
)
from bench.errors import UsageError
from protocol.constants import ControlLaw
from protocol.registers import by_name

if TYPE_CHECKING:
    from bench.workflows.design import DesignOptions, DesignResult

NAME = "design"
HELP = "design PFC-O gains from model.json (and load them)"

MODEL_SUFFIX = ".json"
"""What a model file written by ``identify`` ends in."""


def parse_poles(text: str) -> list[complex]:
    """``"0.05,0.04,0.001"`` (complex as ``0.3+0.2j``) -> poles; UsageError naming the bad item."""
    poles: list[complex] = []
    for item in text.split(","):
        try:
            value = complex(item.strip().replace(" ", ""))
        except ValueError:
            raise UsageError(f"--observer-poles: {item.strip()!r} is not a number") from None
        poles.append(value.real if value.imag == 0 else value)
    return poles


def register(subparsers: argparse._SubParsersAction) -> None:
    from bench.design.design import DESIGN_FIRST_MOVE_FACTOR, DESIGN_REFERENCE_STEP
    from bench.design.horizon import DESIGN_HORIZON_SEARCH_MAX
    from bench.design.laws import law_name
    from bench.design.registers import BANK_NAMES

    parser = subparsers.add_parser(NAME, help=HELP, description=__doc__.split("\n\n")[0])
    parser.add_argument("model", type=Path, help="model.json written by 'pneumo-bench identify'")
    parser.add_argument("--psi", type=float, required=True, help="reference trajectory pole of eq (15), 0..1")
    parser.add_argument("--n", type=int, help="coincidence point (default: the paper's search procedure)")
    parser.add_argument(
        "--n-max",
        type=int,
        default=DESIGN_HORIZON_SEARCH_MAX,
        help="largest n the search tries (default %(default)s)",
    )
    parser.add_argument("--observer-poles", required=True, help="one per state, e.g. 0.05,0.04,0.001")
    parser.add_argument("--bank", choices=BANK_NAMES, help="gain bank (default from the model's output)")
    parser.add_argument(
        "--law",
        default=law_name(ControlLaw.OFFSET_FREE).replace("_", "-"),
        help="offset-free (default) or paper (the paper's PFC-O); offset_free is the same",
    )
    parser.add_argument(
        "--step",
        type=float,
        help=f"reference step of the first-move check, model unit (default {DESIGN_REFERENCE_STEP})",
    )
    parser.add_argument(
        "--max-first-move",
        type=float,
        default=DESIGN_FIRST_MOVE_FACTOR,
        help="allowed first move as a multiple of the PWM limit (default %(default)s)",
    )
    parser.add_argument(
        "--pwm-limit",
        type=float,
        default=float(by_name("PWM_LIMIT").maximum),
        help="PWM limit (default %(default)s)",
    )
    parser.add_argument(
        "--out", type=Path, help="folder for design.json/design.md (default: the model's folder)"
    )
    parser.add_argument("--json", action="store_true", help="print design.json on stdout")
    parser.add_argument("--apply", action="store_true", help="write the gains to the board (idle) and verify")
    parser.add_argument(
        "--verify-step",
        type=float,
        metavar="SIZE",
        help="with --apply: run a step of SIZE (mm or N) with the gains the board had and the new ones",
    )
    add_board_argument(parser)
    add_port_arguments(parser, default_speed="max")
    parser.set_defaults(func=_handler)


def check_model_path(path: Path) -> None:
    """Refuse, with what to give instead, a model path that is not a model file (UsageError)."""
    if path.is_dir():
        raise UsageError(
            f"{str(path)!r} is a folder: give the model.json in it ('pneumo-bench identify' writes one)"
        )
    if path.suffix.lower() != MODEL_SUFFIX and path.is_file():
        raise UsageError(
            f"{str(path)!r} is not a model file: design takes the model.json that 'pneumo-bench identify' "
            "writes (a campaign file states its gains itself: 'pneumo-bench campaign run' designs them)"
        )


def design_options(args: argparse.Namespace) -> DesignOptions:
    """The workflow's options from the command's flags (UsageError for a bad law or pole list)."""
    from bench.design.laws import parse_law
    from bench.workflows.design import DesignOptions

    check_model_path(args.model)
    try:
        law = parse_law(args.law.replace("-", "_"))
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return DesignOptions(
        model=args.model,
        psi=args.psi,
        observer_poles=parse_poles(args.observer_poles),
        n=args.n,
        n_max=args.n_max,
        bank=args.bank,
        law=law,
        step=args.step,
        max_first_move=args.max_first_move,
        pwm_limit=args.pwm_limit,
        out=args.out,
        apply=args.apply,
        verify_step=args.verify_step,
        board=args.board,
        session=session_options(args),
    )


def _seconds(value: float | None) -> str:
    return "never" if value is None else f"{value:.2f} s"


def print_result(result: DesignResult, options: DesignOptions, as_json: bool) -> None:
    if as_json:
        print(json_text(result.body), flush=True)
        return
    design, unit = result.design, result.unit
    print(
        f"{result.bank} bank: n = {design.gains.n}, Pc = {design.gains.pc:.6g}, Kc = "
        f"{[round(v, 6) for v in design.gains.kc]}, K_ob = {[round(v, 4) for v in design.k_ob]}"
    )
    print(
        f"eq (23) poles {[f'{p:.4f}' for p in design.verdict.pfc]}, stable; first move "
        f"{design.first_move.pwm:.1f} PWM for {design.first_move.step:g} {unit}"
    )
    if result.applied is not None:
        body = result.body
        stored = (
            f"saved in its non-volatile store (NV_SAVES {body.get('nv_saves')})"
            if body.get("saved")
            else "not saved: the board has no non-volatile store (the gains hold until its next reset)"
        )
        print(f"applied to board 0x{options.board:02X}, verified by read-back, {stored}")
        verify = body.get("verify_step")
        if verify is not None:
            pc = f"{result.bank.upper()}_PC"
            for label in ("before", "after"):
                r = verify[label]
                print(
                    f"verify step {verify['step']:g} {unit}, gains {label}: {pc} {r[pc]:.6g}, rise "
                    f"{_seconds(r['rise_s'])}, settling {_seconds(r['settling_s'])}, overshoot "
                    f"{r['overshoot_pct']:.1f} %, e_ss {r['ess_pct']:.3f} %"
                )
        print(
            f"the board holds the design's gains and, as before, its calibration and limits "
            f"(read back by name: {len(body.get('left_as_expected', []))} registers)"
        )
    print(f"wrote {result.json_path} and {result.markdown_path}")


async def _main(args: argparse.Namespace) -> int:
    from bench.workflows.design import run_design

    if args.verify_step is not None and not args.apply:
        raise UsageError("--verify-step needs --apply")
    options = design_options(args)
    print_result(await run_design(options), options, args.json)
    return EXIT_OK


def _handler(args: argparse.Namespace) -> int:
    return run(_main(args))
