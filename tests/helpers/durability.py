"""Measurements of what survives a SIGKILL and a lossy link, shared by the tests and
``benchmarks/bench_reliability.py``: kill a campaign at a moment, read how far the emulator ran, count the
window ticks it ran that the run's database does not hold; run a campaign over a faulty link and account
for every sample of every window."""

from __future__ import annotations

import asyncio
import json
import random
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import CampaignResult, run_campaign
from bench.client import BoardClient
from bench.store import RunStore
from helpers.processes import ENV, ROOT, bench_argv
from protocol.constants import BRIDGE_ADDRESS

CAMPAIGNS = ROOT / "tests" / "helpers" / "campaigns"
KILLED_CAMPAIGN = CAMPAIGNS / "killed_short.toml"
EVERY_KIND_CAMPAIGN = CAMPAIGNS / "every_kind_short.toml"

LINK_COUNTERS = ("CRC_ERRORS", "FRAMING_ERRORS", "WRITES_SERVED", "RETRIES_ANSWERED")
"""Bridge registers a fault campaign reads before and after."""


def campaign_process(*args: str) -> subprocess.Popen[str]:
    """``pneumo-bench campaign ARGS`` as a subprocess (stderr piped, for its progress lines)."""
    return subprocess.Popen(
        bench_argv("campaign", *args), env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    )


async def ticks_run(url: str) -> int:
    """The emulator's TICK once the credit granted before a kill has run out: an upper bound of its TICK at
    the kill (in lockstep it cannot run further)."""
    async with await BoardClient.connect(url) as client:
        while True:
            state = await client.read_raw(BRIDGE_ADDRESS, ["TICK", "CREDIT_REMAINING"])
            if state["CREDIT_REMAINING"] == 0:
                return state["TICK"]
            await asyncio.sleep(0.01)


def loss_ticks(out: Path, ran: int) -> int | None:
    """Window ticks the device ran (up to tick ``ran - 1``) beyond the last tick committed to the database of
    the run in progress in results folder ``out``; None when no window was open and running."""
    loss = None
    for db in (out / "runs").rglob("*.db"):
        with RunStore.open(db) as store:
            for run in store.runs():
                if run.status != "started" or ran <= run.start_tick:
                    continue
                window = next(s["record_ticks"] for s in run.metadata["plan"] if "record_ticks" in s)
                end = run.start_tick + window
                committed = run.start_tick - 1
                for sample in store.iter_samples(run.run_id):
                    committed = max(committed, sample.tick)
                for gap in store.gaps(run.run_id):
                    committed = max(committed, gap.last_tick)
                loss = max(loss or 0, max(0, min(ran - 1, end - 1) - committed))
    return loss


def timed_campaign(args: list[str]) -> tuple[float, float, float]:
    """A whole campaign: (its wall time, when its first run ended, when its report began), s from start."""
    t0 = time.monotonic()
    process = campaign_process(*args)
    first = report = None
    assert process.stderr is not None
    for line in process.stderr:
        now = time.monotonic() - t0
        if first is None and line.startswith("[1/"):
            first = now
        if line.startswith("building the report"):
            report = now
    if process.wait(timeout=300) != 0 or first is None or report is None:
        raise RuntimeError("the reference campaign did not complete")
    return time.monotonic() - t0, first, report


@dataclass(frozen=True)
class Kill:
    """One SIGKILL: over the whole campaign (``window`` False) or after a run's database appeared."""

    window: bool
    at_s: float
    loss_ticks: int | None


def kill_campaign(url: str, out: Path, at_s: float, *, after_window_opens: bool) -> Kill:
    """Start the short campaign against ``url``, SIGKILL it ``at_s`` after its start (or after its first run
    database appears), and measure the loss."""
    victim = campaign_process("run", str(KILLED_CAMPAIGN), "--port", url, "--out", str(out))
    if after_window_opens:
        while not list((out / "runs").rglob("*.db")) and victim.poll() is None:
            time.sleep(0.002)
    time.sleep(at_s)
    victim.send_signal(signal.SIGKILL)
    victim.wait(timeout=30)
    ran = asyncio.run(ticks_run(url))
    return Kill(after_window_opens, at_s, loss_ticks(out, ran) if out.exists() else None)


def kill_moments(rng: random.Random, kills: int, span_s: float, window_s: float) -> list[tuple[bool, float]]:
    """``kills`` moments evenly over the whole campaign, as many again evenly over a recording window."""
    whole = [(False, (k + rng.random()) / kills * span_s) for k in range(kills)]
    return whole + [(True, (k + rng.random()) / kills * window_s) for k in range(kills)]


@dataclass(frozen=True)
class FaultCampaign:
    """A campaign run over a faulty link, and the emulator's counters around it."""

    result: CampaignResult
    results: ResultsDir
    before: dict[str, int]
    after: dict[str, int]
    windows: dict[str, tuple[str, int, int, int]]
    """Run key -> (status, window ticks, samples, counted lost samples)."""

    @property
    def uncounted_lost(self) -> int:
        """Window ticks of completed runs neither stored as a sample nor counted in a gap."""
        return sum(w - s - lost for status, w, s, lost in self.windows.values() if status == "completed")


async def _counters(url: str, faults: tuple[int, int] | None) -> dict[str, int]:
    async with await BoardClient.connect(url) as client:
        if faults is not None:
            await client.set_link_faults(drop_ppm=faults[0], ber_ppm=faults[1])
        return await client.read_raw(BRIDGE_ADDRESS, LINK_COUNTERS)


def vertical_plant_file(folder: Path) -> Path:
    """A plant parameter file of the default plant mounted rod down (the mass experiment needs gravity)."""
    path = folder / "vertical.json"
    path.write_text(json.dumps({"kind": "nonlinear", "mechanics": {"mounting": "vertical"}}))
    return path


def fault_campaign(url: str, out: Path, drop_ppm: int, ber_ppm: int) -> FaultCampaign:
    """Set the link faults, run every kind's short campaign against ``url``, clear nothing (the caller
    owns the emulator), and account for every run's window."""
    spec = load_campaign(EVERY_KIND_CAMPAIGN)
    results = ResultsDir.create(out, spec, None)
    before = asyncio.run(_counters(url, (drop_ppm, ber_ppm)))
    result = asyncio.run(run_campaign(spec, results, port=url))
    after = asyncio.run(_counters(url, None))
    windows = {}
    for run in spec.runs():
        with RunStore.open(results.db_path(run)) as store:
            (info,) = store.runs()
            lost = sum(g.lost_samples for g in store.gaps(info.run_id))
            windows[run.key] = (
                info.status,
                run.plan().record.duration,
                store.sample_count(info.run_id),
                lost,
            )
    return FaultCampaign(result, results, before, after, windows)
