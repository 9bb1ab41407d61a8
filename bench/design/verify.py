"""Close the loop on the board: run the same step with the paper's default gains and with a new design.

Used by ``pneumo-bench design --apply --verify-step SIZE``. The bank is loaded with the protocol table's
defaults (the paper's models and gains, eq 6/7 with Section 7's parameters), the step is run; then the
design's bank is loaded back and the step runs again. Both records go into one run database beside the
design; their step metrics (rise 10-90 %, settling 2 %, overshoot, %e_ss: ``bench.report.metrics``) are
returned side by side. The board ends with the design's gains loaded.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from bench.client import BoardClient
from bench.design.apply import write_verified
from bench.design.design import Design
from bench.design.registers import CONTROL_LAW_REGISTER, design_raw_values
from bench.errors import UsageError
from protocol.constants import DeviceKind, Mode
from protocol.registers import by_name, defaults

DESIGN_VERIFY_PARAMS: dict[str, dict[str, float]] = {
    "position": {"start_mm": 100.0, "pre_s": 1.0, "duration_s": 4.0},
    "force": {"clamp_mm": 100.0, "start_n": 0.0, "pre_s": 1.0, "duration_s": 3.0},
}
"""``design --apply --verify-step SIZE``: the step run with the paper's gains and with the new ones
(position: from start_mm to start_mm + SIZE, rod free; force: rod clamped, start_n to start_n + SIZE)."""

STEP_KIND = {"position": "position_step", "force": "force_step"}
OUTPUT = {"position": "position_mm", "force": "force_n"}


def paper_bank_raw(bank: str, names: list[str]) -> dict[str, int]:
    """The table's default raw values of the bank's registers (the paper's design)."""
    table = defaults(DeviceKind.ACTUATOR)
    return {name: table[by_name(name).address] for name in names}


async def _run_step(
    client: BoardClient,
    board: int,
    bank: str,
    size: float,
    db_path: Path,
    label: str,
    settings: dict[str, float],
) -> dict[str, Any]:
    from bench.experiments.catalog import KINDS
    from bench.experiments.executor import PlanExecutor
    from bench.experiments.hands import EmulatorHands, OperatorHands
    from bench.experiments.params import check_params
    from bench.report.metrics import step_metrics
    from bench.store import RunStore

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
        samples = store.samples(outcome.run_id, board)
    t = np.array([s.time_s for s in samples])
    y = np.array([getattr(s, OUTPUT[bank]) for s in samples])
    metrics = step_metrics(t, y, t_step_s=float(params["pre_s"]), initial=start, reference=target)
    return {"run_id": outcome.run_id, "gains": label, **metrics.as_dict()}


async def compare_with_paper_gains(
    client: BoardClient,
    board: int,
    design: Design,
    bank: str,
    size: float,
    db_path: Path | None = None,
    settings: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Step metrics with the paper's gains and with ``design``'s, same step, same board, same law
    (``settings``: other registers written before each run, e.g. the linear plant's force limit off)."""
    if bank not in STEP_KIND:
        raise UsageError(f"--verify-step runs a position or force step; the {bank} bank has none")
    ours = design_raw_values(design, bank)
    paper = paper_bank_raw(bank, [name for name in ours if name != CONTROL_LAW_REGISTER])
    paper[CONTROL_LAW_REGISTER] = ours[CONTROL_LAW_REGISTER]
    if db_path is None:
        db_path = Path(tempfile.mkdtemp(prefix="pneumo-verify-")) / "verify.db"
    results: dict[str, Any] = {"db": str(db_path), "step": size}
    for label, raw in (("paper", paper), ("design", ours)):
        await client.write(board, {"MODE": int(Mode.IDLE)})  # gain banks are written only while idle
        await write_verified(client, board, raw)
        results[label] = await _run_step(client, board, bank, size, db_path, label, dict(settings or {}))
    await client.write(board, {"MODE": int(Mode.IDLE)})
    return results
