"""The executor in real time (the hardware path): SyncWrites scheduled ahead land at their tick, and an
operator's fixture steps (asked and waited for) shift the rest of the plan. Exercised on the built-in
emulator in real time, where nothing waits for the bench."""

from __future__ import annotations

import asyncio
from pathlib import Path

import numpy as np
import pytest

from bench.client import BoardClient
from bench.experiments.executor import PlanExecutor
from bench.experiments.hands import OperatorHands
from bench.experiments.kinds import KINDS
from bench.experiments.params import check_params
from bench.experiments.plan import Fixture
from bench.launcher import launch_emulator
from bench.report.runs import load_run
from protocol.constants import TimeMode

SPEED = 1.0
"""Device time at wall time: the schedule's leads (0.2 s, at least 50 ms) are wall time as on a rig; at
10x a loaded machine's 0.1 s stall was 100 ticks, and the step landed a second late (the window then
stretches by design, which is not what this test is about)."""


def force_step_plan():
    kind = KINDS["force_step"]
    given = {"clamp_mm": 100.0, "target_n": 50.0, "pre_s": 0.5, "duration_s": 1.5, "settle_s": 0.5}
    params, _ = check_params(kind.params, given, "")
    return kind.build(params)


async def test_real_time_plan_with_an_operator(tmp_path: Path) -> None:
    prompts: list[str] = []

    async def operator(instruction: str) -> None:
        prompts.append(instruction)
        await asyncio.sleep(0.2)  # the operator takes a while: 0.2 s is 20 ticks at 1x

    handle = await launch_emulator(plant="linear", speed=SPEED)
    try:
        client = await BoardClient.connect(handle.url)
        try:
            assert client.time_mode is not TimeMode.LOCKSTEP
            executor = PlanExecutor(client, 0x10, OperatorHands(operator))
            plan = force_step_plan()
            # a 500 ms watchdog is tight for a loaded machine's scheduler between two keep-alives; this
            # test is about the schedule, not the watchdog
            registers = {"FORCE_LIMIT": 0, "WATCHDOG_MS": 5000}
            outcome = await executor.run(
                plan, db_path=tmp_path / "rt.db", experiment="force_step", registers=registers
            )
        finally:
            await client.close()
    finally:
        await handle.stop()

    assert outcome.status == "completed"
    assert outcome.samples == plan.record.duration and outcome.lost_samples == 0
    assert prompts == [
        "Remove the mass from the rod and release the rod clamp",
        "Clamp the rod where it is",
        "Release the rod clamp",
    ]
    ticks = [e["tick"] for e in outcome.events]
    assert ticks == sorted(ticks)
    by_label = {e["label"]: e for e in outcome.events}
    # everything after the operator's clamp moved with it, by at least the time the operator took
    assert by_label["clamp rod"]["tick"] - by_label["no mass, rod free"]["tick"] >= 50 + 0.2 * SPEED / 0.01
    # the step was scheduled ahead and landed at exactly its tick, 0.5 s into the record
    assert by_label["step"]["time_s"] == pytest.approx(0.5)
    data = load_run(tmp_path / "rt.db")
    first = int(np.argmax(data.setpoint != data.setpoint[0]))
    assert data.time_s[first] == pytest.approx(0.5, abs=1e-9)


async def test_the_operator_is_asked_only_for_changes() -> None:
    prompts: list[str] = []

    async def operator(instruction: str) -> None:
        prompts.append(instruction)

    hands = OperatorHands(operator)
    assert await hands.apply(Fixture(0, payload_kg=3.0)) is True
    assert await hands.apply(Fixture(5, payload_kg=3.0)) is False
    assert await hands.apply(Fixture(9, payload_kg=0.0, clamped=True)) is True
    assert prompts == [
        "Attach a 3 kg mass to the rod (the rod must hang vertically, rod down, so that the mass pulls "
        "along it)",
        "Remove the mass from the rod and clamp the rod where it is",
    ]
