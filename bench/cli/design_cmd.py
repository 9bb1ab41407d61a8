"""``pneumo-bench design``: PFC-O gains and observer from a model file, checked, optionally applied.

    pneumo-bench design model.json --psi 0.95 --n 2 --observer-poles 0.05,0.04,0.001
                        [--bank position|force|compliance] [--law offset-free|paper] [--apply [--port URL]]

Without --n the paper's procedure picks n (search n = 1.. for the loop closest to psi). The design is
refused, with the reasons, when it is unstable (eq 22, 23) or its first move for the stated reference step
exceeds the PWM limit by more than the stated factor. --apply writes the bank to an idle board and reads it
back; --verify-step additionally runs a step on the board with the paper's default gains and with the new
ones and puts both results in the design report.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bench.cli.common import EXIT_OK, add_board_argument, add_port_arguments, connected, run
from bench.cli.identify_cmd import board_settings
from bench.design.design import DESIGN_FIRST_MOVE_FACTOR, DESIGN_REFERENCE_STEP
from bench.design.horizon import DESIGN_HORIZON_SEARCH_MAX
from bench.design.laws import law_name, parse_law
from bench.design.response import DESIGN_RESPONSE_S
from bench.errors import UsageError
from protocol.constants import ControlLaw
from protocol.register_map import GAIN_BANKS
from protocol.registers import by_name

if TYPE_CHECKING:
    from bench.design.design import Design
    from bench.design.horizon import HorizonSearch
    from bench.design.response import StepResponse
    from bench.identify.model_file import ModelFile

BANK_NAMES: tuple[str, ...] = tuple(name.lower() for name in GAIN_BANKS)

OUTPUT_BANK = {"position_mm": "position", "force_n": "force"}
BANK_UNIT = {"position": "mm", "force": "N", "compliance": "N"}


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
    parser = subparsers.add_parser(
        "design",
        help="design PFC-O gains from model.json (and load them)",
        description=__doc__.split("\n\n")[0],
    )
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
        default=law_name(ControlLaw.OFFSET_FREE),
        help="offset-free (default) or paper (the paper's PFC-O)",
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
        help="with --apply: run a step of SIZE (mm or N) with the paper's gains and the new ones",
    )
    add_board_argument(parser)
    add_port_arguments(parser, default_speed="max")
    parser.set_defaults(func=_handler)


def _bank(args: argparse.Namespace, model: ModelFile) -> str:
    if args.bank:
        return args.bank
    if model.output in OUTPUT_BANK:
        return OUTPUT_BANK[model.output]
    raise UsageError(f"model output {model.output!r} does not say which bank: give --bank")


def make_design(args: argparse.Namespace, model: ModelFile, bank: str) -> tuple[Design, HorizonSearch | None]:
    """The checked design for the command's arguments (DesignRefused / ValueError as UsageError)."""
    from bench.design.design import DesignRefused, design_pfc_o
    from bench.design.horizon import search_horizon
    from bench.design.statespace import companion_form

    try:
        law = parse_law(args.law)
        ss = companion_form(model.a, model.b, model.nk)
        search = search_horizon(ss, args.psi, args.n_max) if args.n is None else None
        n = search.chosen.n if search is not None else args.n
        step = args.step if args.step is not None else DESIGN_REFERENCE_STEP[bank]
        design = design_pfc_o(
            ss,
            ts_s=model.ts,
            psi=args.psi,
            n=n,
            observer_poles=parse_poles(args.observer_poles),
            law=law,
            reference_step=step,
            pwm_limit=args.pwm_limit,
            max_first_move_factor=args.max_first_move,
            unit=BANK_UNIT[bank],
        )
    except DesignRefused as exc:
        raise UsageError("; ".join(["design refused", *exc.reasons])) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return design, search


def responses(design: Design, args: argparse.Namespace) -> dict[str, StepResponse]:
    """Linear step responses on the model: the check's step unsaturated and with the PWM limit."""
    from bench.design.response import step_response

    n = round(DESIGN_RESPONSE_S / design.ts_s)
    common: dict[str, Any] = {"step": design.first_move.step, "n_samples": n, "ts_s": design.ts_s}
    return {
        "unsaturated": step_response(design.model, design.gains, design.k_ob_array(), design.law, **common),
        "pwm-limited": step_response(
            design.model, design.gains, design.k_ob_array(), design.law, pwm_limit=args.pwm_limit, **common
        ),
    }


async def _apply(args: argparse.Namespace, design: Design, bank: str, out_dir: Path) -> dict[str, Any]:
    from bench.design.apply import apply_design

    async with connected(args) as (client, _handle):
        result = await apply_design(client, args.board, design, bank)
        out: dict[str, Any] = {"applied": True, "verified": result.verified, "board": args.board}
        if args.verify_step is not None:
            from bench.design.verify import compare_with_paper_gains

            out["verify_step"] = await compare_with_paper_gains(
                client,
                args.board,
                design,
                bank,
                args.verify_step,
                db_path=out_dir / "verify.db",
                settings=board_settings(args),
            )
    return out


async def _main(args: argparse.Namespace) -> int:
    if args.verify_step is not None and not args.apply:
        raise UsageError("--verify-step needs --apply")
    from bench.design.registers import bank_raw_values
    from bench.report.design import DESIGN_JSON, DESIGN_MD, STEP_PNG, design_dict, design_markdown, plot_step
    from bench.workflows.model_files import load_model

    model = load_model(args.model)
    bank = _bank(args, model)
    design, search = make_design(args, model, bank)
    try:
        raw = bank_raw_values(design, bank)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    steps = responses(design, args)
    body = design_dict(design, bank=bank, raw=raw, search=search, responses=steps, model_path=str(args.model))
    out_dir = args.out or args.model.parent
    out_dir.mkdir(parents=True, exist_ok=True)
    if args.apply:
        body.update(await _apply(args, design, bank, out_dir))
    plot_step(out_dir / STEP_PNG, steps, BANK_UNIT[bank])
    (out_dir / DESIGN_JSON).write_text(json.dumps(body, indent=2) + "\n")
    (out_dir / DESIGN_MD).write_text(design_markdown(body, BANK_UNIT[bank]))
    if args.json:
        print(json.dumps(body, sort_keys=True))
    else:
        print(
            f"{bank} bank: n = {design.gains.n}, Pc = {design.gains.pc:.6g}, Kc = "
            f"{[round(v, 6) for v in design.gains.kc]}, K_ob = {[round(v, 4) for v in design.k_ob]}"
        )
        print(
            f"eq (23) poles {[f'{p:.4f}' for p in design.verdict.pfc]}, stable; first move "
            f"{design.first_move.pwm:.1f} PWM for {design.first_move.step:g} {BANK_UNIT[bank]}"
        )
        if args.apply:
            print(f"applied to board 0x{args.board:02X} and verified by read-back")
        print(f"wrote {out_dir / DESIGN_JSON} and {out_dir / DESIGN_MD}")
    return EXIT_OK


def _handler(args: argparse.Namespace) -> int:
    return run(_main(args))
