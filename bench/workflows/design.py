"""``pneumo-bench design`` as a library call: design from a model file, download to a board, step on it.

:func:`run_design` takes a :class:`DesignOptions` and does what the command does: the checked design
(:func:`bench.design.design.design_pfc_o`, with the paper's search for n when none is given), its linear
step responses, and ``design.json``, ``design.md`` and ``design_step.png`` (:mod:`bench.report.design`).
With ``apply`` it opens a session and downloads the bank:

- **Download** (:func:`apply_design`). Gain-bank registers are written only while the board is idle (the
  board refuses them otherwise with WRONG_MODE): MODE is read first and a running board is refused,
  untouched. A bank spans more registers than one atomic write carries, so it goes in consecutive writes;
  the board being idle, no controller ever runs on half a bank. CONTROL_LAW (global) is written with it.
  Then every register is read back raw and compared with what was sent, and the board's configuration is
  saved in its non-volatile store (:func:`bench.workflows.nvstore.save_configuration`), so that every reset
  (the fixture's before each run, a power cycle) keeps the design's gains.
- **Verify step** (:func:`compare_before_and_after`). The same step runs with the bank the board had
  before the download and with the design's, each written as the run's settings after the reset that
  starts it; the board's calibration and limits are those it has. Both records go into one run database
  beside the design, each with the registers it ran on; their step metrics (rise 10-90 %, settling 2 %,
  overshoot, %e_ss: :mod:`bench.report.metrics`) are returned side by side.
- **Left as it should be** (:func:`leave_board_with`): the saved configuration restored, then the design's
  bank and the board's calibration and limits (:data:`KEPT_REGISTERS`, as read before the download) read
  back by name and compared.
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bench.client import BoardClient
from bench.design.design import (
    DESIGN_FIRST_MOVE_FACTOR,
    DESIGN_REFERENCE_STEP,
    Design,
    DesignRefused,
    design_pfc_o,
)
from bench.design.horizon import DESIGN_HORIZON_SEARCH_MAX, HorizonSearch, search_horizon
from bench.design.registers import bank_raw_values, design_raw_values
from bench.design.response import DESIGN_RESPONSE_S, StepResponse, step_response
from bench.design.statespace import companion_form
from bench.errors import BoardNotIdle, UsageError, VerifyFailed
from bench.experiments.executor import PlanExecutor
from bench.experiments.hands import EmulatorHands, OperatorHands
from bench.experiments.kinds import KINDS
from bench.experiments.params import check_params
from bench.identify.model_file import ModelFile
from bench.report.design import DESIGN_JSON, DESIGN_MD, STEP_PNG, design_dict, design_markdown, plot_step
from bench.report.metrics import step_metrics
from bench.store import RunStore
from bench.workflows.model_files import load_model
from bench.workflows.nvstore import save_configuration
from bench.workflows.session import SessionOptions, open_session, plant_settings
from protocol.constants import (
    DEFAULT_ACTUATOR_ADDRESS,
    MAX_READ_REGISTERS,
    MAX_WRITE_REGISTERS,
    ControlLaw,
    DeviceKind,
    Mode,
    NvCommand,
)
from protocol.registers import by_name, defaults
from protocol.values import to_engineering

MODE_REGISTER = "MODE"

DESIGN_VERIFY_PARAMS: dict[str, dict[str, float]] = {
    "position": {"start_mm": 100.0, "pre_s": 1.0, "duration_s": 4.0},
    "force": {"clamp_mm": 100.0, "start_n": 0.0, "pre_s": 1.0, "duration_s": 3.0},
}
"""``design --apply --verify-step SIZE``: the step run with the paper's gains and with the new ones
(position: from start_mm to start_mm + SIZE, rod free; force: rod clamped, start_n to start_n + SIZE)."""

STEP_KIND = {"position": "position_step", "force": "force_step"}
OUTPUT = {"position": "position_mm", "force": "force_n"}
OUTPUT_BANK = {"position_mm": "position", "force_n": "force"}
"""The bank a model is designed for when none is named: from the model's output."""
BANK_UNIT = {"position": "mm", "force": "N", "compliance": "N"}
VERIFY_DB = "verify.db"
KEPT_REGISTERS: tuple[str, ...] = (
    "PWM_DEADZONE", "POSITION_KNEE_COMMAND", "POSITION_KNEE_PWM", "POSITION_DEADBAND", "FORCE_PWM_DITHER",
    "PWM_LIMIT", "SOFT_MIN", "SOFT_MAX", "FORCE_LIMIT", "WATCHDOG_MS",
)  # fmt: skip
"""What a download must leave as it was (the calibration, the limits): checked by name afterwards."""


@dataclass(frozen=True)
class ApplyResult:
    """What was written to the board (raw values) and that the read-back matched."""

    address: int
    bank: str
    written: dict[str, int]
    verified: bool


@dataclass(frozen=True)
class DesignOptions:
    """Everything ``pneumo-bench design`` is told: the model file, the design's parameters (psi, n or the
    search up to ``n_max``, observer poles, bank, law), the first-move check (``step``, ``max_first_move``
    x ``pwm_limit``), the output folder (default: the model's) and, with ``apply``, the board and the size
    of the verify step."""

    model: Path
    psi: float
    observer_poles: Sequence[complex]
    n: int | None = None
    n_max: int = DESIGN_HORIZON_SEARCH_MAX
    bank: str | None = None
    law: ControlLaw = ControlLaw.OFFSET_FREE
    step: float | None = None
    max_first_move: float = DESIGN_FIRST_MOVE_FACTOR
    pwm_limit: float = float(by_name("PWM_LIMIT").maximum)
    out: Path | None = None
    apply: bool = False
    verify_step: float | None = None
    board: int = DEFAULT_ACTUATOR_ADDRESS
    session: SessionOptions = field(default_factory=SessionOptions)

    @property
    def out_dir(self) -> Path:
        """Where design.json, design.md and the figure go."""
        return self.out or self.model.parent


@dataclass(frozen=True)
class DesignResult:
    """What :func:`run_design` made: the design, its bank, design.json's content and the files written."""

    design: Design
    bank: str
    body: dict[str, Any]
    json_path: Path
    markdown_path: Path
    figure_path: Path
    applied: ApplyResult | None = None

    @property
    def unit(self) -> str:
        return BANK_UNIT[self.bank]


def choose_bank(options: DesignOptions, model: ModelFile) -> str:
    """The bank named by the options, else the one the model's output says."""
    if options.bank:
        return options.bank
    if model.output in OUTPUT_BANK:
        return OUTPUT_BANK[model.output]
    raise UsageError(f"model output {model.output!r} does not say which bank: give --bank")


def make_design(options: DesignOptions, model: ModelFile, bank: str) -> tuple[Design, HorizonSearch | None]:
    """The checked design for the options (DesignRefused / ValueError as UsageError)."""
    try:
        ss = companion_form(model.a, model.b, model.nk)
        search = search_horizon(ss, options.psi, options.n_max) if options.n is None else None
        n = search.chosen.n if search is not None else options.n
        assert n is not None
        step = options.step if options.step is not None else DESIGN_REFERENCE_STEP[bank]
        design = design_pfc_o(
            ss,
            ts_s=model.ts,
            psi=options.psi,
            n=n,
            observer_poles=options.observer_poles,
            law=options.law,
            reference_step=step,
            pwm_limit=options.pwm_limit,
            max_first_move_factor=options.max_first_move,
            unit=BANK_UNIT[bank],
        )
    except DesignRefused as exc:
        raise UsageError("; ".join(["design refused", *exc.reasons])) from None
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    return design, search


def responses(design: Design, pwm_limit: float) -> dict[str, StepResponse]:
    """Linear step responses on the model: the check's step unsaturated and with the PWM limit."""
    n = round(DESIGN_RESPONSE_S / design.ts_s)
    common: dict[str, Any] = {"step": design.first_move.step, "n_samples": n, "ts_s": design.ts_s}
    return {
        "unsaturated": step_response(design.model, design.gains, design.k_ob_array(), design.law, **common),
        "pwm-limited": step_response(
            design.model, design.gains, design.k_ob_array(), design.law, pwm_limit=pwm_limit, **common
        ),
    }


def _chunks(values: Mapping[str, int], size: int) -> list[dict[str, int]]:
    items = list(values.items())
    return [dict(items[i : i + size]) for i in range(0, len(items), size)]


async def write_verified(client: BoardClient, address: int, raw: Mapping[str, int]) -> None:
    """Write ``raw`` in chunks of one atomic write each, read every register back, raise on a mismatch."""
    for chunk in _chunks(raw, MAX_WRITE_REGISTERS):
        await client.write_raw(address, chunk)
    read: dict[str, int] = {}
    names = list(raw)
    for i in range(0, len(names), MAX_READ_REGISTERS):
        read.update(await client.read_raw(address, names[i : i + MAX_READ_REGISTERS]))
    mismatches = {name: (raw[name], read.get(name, -1)) for name in raw if read.get(name) != raw[name]}
    if mismatches:
        raise VerifyFailed(address, mismatches)


async def apply_design(client: BoardClient, address: int, design: Design, bank: str) -> ApplyResult:
    """Write ``design`` into ``bank`` of the board at ``address`` (idle only) and verify the read-back.

    Raises ValueError when the design does not fit the bank's registers (nothing is sent),
    :class:`BoardNotIdle` when the board is running, :class:`VerifyFailed` on a read-back mismatch.
    """
    raw = design_raw_values(design, bank)
    mode = (await client.read_raw(address, [MODE_REGISTER]))[MODE_REGISTER]
    if mode != int(Mode.IDLE):
        name = Mode(mode).name if mode in {int(m) for m in Mode} else str(mode)
        raise BoardNotIdle(
            f"board 0x{address:02X} is in mode {name}: gains are written only while it is idle "
            f"(set it idle first: pneumo-bench set --mode idle)"
        )
    await write_verified(client, address, raw)
    return ApplyResult(address=address, bank=bank, written=raw, verified=True)


def paper_bank_raw(bank: str, names: list[str]) -> dict[str, int]:
    """The table's default raw values of the bank's registers (the paper's design)."""
    table = defaults(DeviceKind.ACTUATOR)
    return {name: table[by_name(name).address] for name in names}


async def read_raw(client: BoardClient, address: int, names: Sequence[str]) -> dict[str, int]:
    """Raw values of ``names``, in reads of at most MAX_READ_REGISTERS."""
    values: dict[str, int] = {}
    names = list(names)
    for i in range(0, len(names), MAX_READ_REGISTERS):
        values.update(await client.read_raw(address, names[i : i + MAX_READ_REGISTERS]))
    return values


def _engineering(raw: Mapping[str, int]) -> dict[str, float]:
    return {name: to_engineering(by_name(name), value) for name, value in raw.items()}


def _ran_with(metadata: Mapping[str, Any], board: int) -> dict[str, Any]:
    """The registers a run's board held after its preparation (its metadata), by name."""
    boards = metadata.get("boards", {})
    entry = boards.get(str(board)) or boards.get(f"0x{board:02X}") or {}
    return dict(entry.get("registers", {}))


async def _run_step(
    client: BoardClient,
    board: int,
    bank: str,
    size: float,
    db_path: Path,
    label: str,
    settings: dict[str, float],
) -> dict[str, Any]:
    kind = KINDS[STEP_KIND[bank]]
    given: dict[str, Any] = dict(DESIGN_VERIFY_PARAMS[bank])
    if bank == "position":
        given["target_mm"] = given["start_mm"] + size
        start, target = given["start_mm"], given["target_mm"]
    else:
        given["target_n"] = given["start_n"] + size
        start, target = given["start_n"], given["target_n"]
    params, _ = check_params(kind.params, given, prefix="")
    kind.check(params)
    hands = EmulatorHands(client, board) if await client.fixture_present() else OperatorHands()
    outcome = await PlanExecutor(client, board, hands).run(
        kind.build(params), db_path=db_path, experiment=f"{kind.name}:{label}", registers=settings
    )
    with RunStore.open(db_path) as store:
        metadata = store.run(outcome.run_id).metadata
        samples = store.samples(outcome.run_id, board)
    t = np.array([s.time_s for s in samples])
    y = np.array([getattr(s, OUTPUT[bank]) for s in samples])
    metrics = step_metrics(t, y, t_step_s=float(params["pre_s"]), initial=start, reference=target)
    ran = _ran_with(metadata, board)
    pc = f"{bank.upper()}_PC"
    return {"run_id": outcome.run_id, "gains": label, pc: ran.get(pc), **metrics.as_dict()}


async def compare_before_and_after(
    client: BoardClient,
    board: int,
    before: Mapping[str, int],
    after: Mapping[str, int],
    bank: str,
    size: float,
    db_path: Path | None = None,
    settings: dict[str, float] | None = None,
) -> dict[str, Any]:
    """The same step run with the bank the board had ``before`` the download and with the one ``after``
    it (raw values, CONTROL_LAW included), on the board as it is otherwise (its calibration and limits);
    ``settings``: other registers written before each run (e.g. the linear plant's force limit off). The
    gains of each run are written as its settings, after the reset that starts every run."""
    if bank not in STEP_KIND:
        raise UsageError(f"--verify-step runs a position or force step; the {bank} bank has none")
    if db_path is None:
        db_path = Path(tempfile.mkdtemp(prefix="pneumo-verify-")) / VERIFY_DB
    results: dict[str, Any] = {"db": str(db_path), "step": size}
    for label, raw in (("before", before), ("after", after)):
        run_settings = {**dict(settings or {}), **_engineering(raw)}
        results[label] = await _run_step(client, board, bank, size, db_path, label, run_settings)
    await client.write(board, {MODE_REGISTER: int(Mode.IDLE)})
    return results


async def leave_board_with(
    client: BoardClient, board: int, expected: Mapping[str, int], stored: bool
) -> None:
    """After the verify runs: the board's saved configuration restored (NV_COMMAND RESTORE; without a store,
    ``expected`` written again), then every register of ``expected`` read back by name and compared
    (VerifyFailed naming each one that differs)."""
    await client.write(board, {MODE_REGISTER: int(Mode.IDLE)})
    if stored:
        await client.write_raw(board, {"NV_COMMAND": int(NvCommand.RESTORE)})
    else:
        for chunk in _chunks(expected, MAX_WRITE_REGISTERS):
            await client.write_raw(board, chunk)
    now = await read_raw(client, board, list(expected))
    mismatches = {name: (want, now.get(name, -1)) for name, want in expected.items() if now.get(name) != want}
    if mismatches:
        raise VerifyFailed(board, mismatches)


async def apply_and_verify(
    options: DesignOptions, design: Design, bank: str, out_dir: Path
) -> tuple[ApplyResult, dict[str, Any]]:
    """Open the options' session, download the design and save it in the board's store, run the verify
    step when asked (the bank the board had before against the design's), and check that the board is left
    with the design's gains and everything else it had; (the download, design.json's keys about it)."""
    async with open_session(options.session) as session:
        client = session.client
        ours = design_raw_values(design, bank)
        kept = await read_raw(client, options.board, [*KEPT_REGISTERS, *ours])
        before = {name: kept[name] for name in ours}
        result = await apply_design(client, options.board, design, bank)
        saved = await save_configuration(client, options.board)
        out: dict[str, Any] = {
            "applied": True,
            "verified": result.verified,
            "board": options.board,
            "saved": saved.stored,
            "nv_saves": saved.saves,
        }
        if options.verify_step is not None:
            out["verify_step"] = await compare_before_and_after(
                client,
                options.board,
                before,
                ours,
                bank,
                options.verify_step,
                db_path=out_dir / VERIFY_DB,
                settings=plant_settings(options.session),
            )
        expected = {**{name: kept[name] for name in KEPT_REGISTERS}, **ours}
        await leave_board_with(client, options.board, expected, saved.stored)
        out["left_as_expected"] = sorted(expected)
    return result, out


async def run_design(options: DesignOptions) -> DesignResult:
    """Design from ``options.model``, write design.json, design.md and the step figure, and (``apply``)
    download and verify; UsageError for a refused design or inconsistent options."""
    if options.verify_step is not None and not options.apply:
        raise UsageError("--verify-step needs --apply")
    model = load_model(options.model)
    bank = choose_bank(options, model)
    design, search = make_design(options, model, bank)
    try:
        raw = bank_raw_values(design, bank)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    steps = responses(design, options.pwm_limit)
    body = design_dict(
        design, bank=bank, raw=raw, search=search, responses=steps, model_path=str(options.model)
    )
    out_dir = options.out_dir
    out_dir.mkdir(parents=True, exist_ok=True)
    applied = None
    if options.apply:
        applied, keys = await apply_and_verify(options, design, bank, out_dir)
        body.update(keys)
    unit = BANK_UNIT[bank]
    figure = plot_step(out_dir / STEP_PNG, steps, unit)
    json_path = out_dir / DESIGN_JSON
    json_path.write_text(json.dumps(body, indent=2) + "\n")
    markdown = out_dir / DESIGN_MD
    markdown.write_text(design_markdown(body, unit))
    return DesignResult(
        design=design,
        bank=bank,
        body=body,
        json_path=json_path,
        markdown_path=markdown,
        figure_path=figure,
        applied=applied,
    )
