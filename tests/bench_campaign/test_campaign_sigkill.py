"""SIGKILL of `campaign run` at moments drawn evenly over a whole short campaign (start-up and handshake
included): the run in progress never loses more than 0.2 s of device time, and resume completes.

Loss is the window's ticks the emulator ran (its TICK once the credit granted before the kill has run out,
which bounds the TICK at the kill from above) beyond the last tick committed to the run's database.
The seed of the kill moments is printed; set PNEUMO_SIGKILL_SEED to replay one.
"""

from __future__ import annotations

import asyncio
import os
import random
import signal
import subprocess
import time
from pathlib import Path

from helpers.processes import ENV, bench_argv, emulator_process

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.client import BoardClient
from bench.store import RunStore
from protocol.constants import BRIDGE_ADDRESS

KILLS = 10
"""Kills drawn over the whole campaign, and as many again over a recording window."""
MAX_LOSS_TICKS = 20
"""0.2 s of device time at Ts = 0.01 s."""

SHORT = """
[campaign]
name = "killed"
seed = 3
[columns.experiment]
plant = "nonlinear"
registers = { PWM_DEADZONE = 40, POSITION_DEADBAND = 0.05 }
[device]
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 100.0
target_mm = 140.0
pre_s = 0.5
duration_s = 3.0
settle_s = 1.0
[[experiment]]
name = "fstep"
kind = "force_step"
clamp_mm = 30.0
target_n = 50.0
pre_s = 0.5
duration_s = 3.0
settle_s = 1.0
"""


async def _ticks_run(url: str) -> int:
    """The emulator's TICK once the credit granted before the kill has run out."""
    async with await BoardClient.connect(url) as client:
        while True:
            state = await client.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
            if state["CREDIT_REMAINING"] == 0:
                return state["TICK"]
            await asyncio.sleep(0.01)


def _loss_ticks(out: Path, ticks_run: int) -> int | None:
    """Window ticks run but not committed, for the run in progress; None when no window was open and
    running (the kill came between runs, before the first or after the last)."""
    loss = None
    for db in (out / "runs").rglob("*.db"):
        with RunStore.open(db) as store:
            for run in store.runs():
                if run.status != "started" or ticks_run <= run.start_tick:
                    continue
                window = next(s["record_ticks"] for s in run.metadata["plan"] if "record_ticks" in s)
                end = run.start_tick + window
                committed = run.start_tick - 1
                for sample in store.iter_samples(run.run_id):
                    committed = max(committed, sample.tick)
                for gap in store.gaps(run.run_id):
                    committed = max(committed, gap.last_tick)
                loss = max(loss or 0, max(0, min(ticks_run - 1, end - 1) - committed))
    return loss


def _timed_run(args: list[str]) -> tuple[float, float, float]:
    """A whole campaign: (its wall time, when its first run started, when its report began), in s."""
    t0 = time.monotonic()
    process = _campaign(*args)
    first = report = None
    assert process.stderr is not None
    for line in process.stderr:
        now = time.monotonic() - t0
        if first is None and line.startswith("[1/"):
            first = now
        if line.startswith("building the report"):
            report = now
    assert process.wait(timeout=300) == 0
    assert first is not None and report is not None
    return time.monotonic() - t0, first, report


def _campaign(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        bench_argv("campaign", *args), env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )


def test_sigkill_at_any_moment_loses_at_most_0_2_s_of_device_time(tmp_path: Path) -> None:
    seed = int(os.environ.get("PNEUMO_SIGKILL_SEED", "0")) or random.SystemRandom().randrange(1, 2**31)
    print(f"SIGKILL test seed {seed} (PNEUMO_SIGKILL_SEED={seed} replays it)")
    rng = random.Random(seed)
    path = tmp_path / "killed.toml"
    path.write_text(SHORT)
    with emulator_process(("--tcp", "0"), seed=2) as info:
        url = info["tcp"]
        span_s, runs_from_s, runs_to_s = _timed_run(
            ["run", str(path), "--port", url, "--out", str(tmp_path / "ref")]
        )
        window_s = (runs_to_s - runs_from_s) / 2  # the two runs' share of the reference's wall time each
        # evenly over the whole campaign (start-up and handshake included) ...
        kills = [("any", (k + rng.random()) / KILLS * span_s) for k in range(KILLS)]
        # ... and evenly over a recording window: after the first run's database appears
        kills += [("window", (k + rng.random()) / KILLS * window_s) for k in range(KILLS)]
        losses: list[tuple[str, float, int | None]] = []
        out = tmp_path / "ref"
        for k, (when, at_s) in enumerate(kills):
            out = tmp_path / f"kill{k}"
            victim = _campaign("run", str(path), "--port", url, "--out", str(out))
            if when == "window":
                while not list((out / "runs").rglob("*.db")) and victim.poll() is None:
                    time.sleep(0.002)
            time.sleep(at_s)
            victim.send_signal(signal.SIGKILL)
            victim.wait(timeout=30)
            ticks_run = asyncio.run(_ticks_run(url))
            losses.append((when, round(at_s, 2), _loss_ticks(out, ticks_run) if out.exists() else None))
        print(f"(kill, moment s, ticks lost; None = no window open) over a {span_s:.1f} s campaign: {losses}")
        in_window = [loss for _, _, loss in losses if loss is not None]
        assert len(in_window) >= KILLS // 2, losses  # the kills did land inside recording windows
        assert max(in_window) <= MAX_LOSS_TICKS, losses
        # the last killed campaign resumes to completion (if the kill came after its results folder existed)
        if (out / "campaign.toml").exists():
            resumed = _campaign("resume", str(out), "--port", url)
            assert resumed.wait(timeout=300) == 0, resumed.stderr.read() if resumed.stderr else ""
            results = ResultsDir.open(out)
            for run in load_campaign(path).runs():
                with RunStore.open(results.db_path(run)) as store:
                    assert [r.status for r in store.runs()] == ["completed"], run.key
