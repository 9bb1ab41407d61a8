"""SIGKILL of `campaign run` at moments drawn evenly over a whole short campaign (start-up and handshake
included) and over its recording windows: the run in progress never loses more than 0.2 s of device time,
and resume completes.

Loss is the window's ticks the emulator ran (its TICK once the credit granted before the kill has run out,
which bounds the TICK at the kill from above) beyond the last tick committed to the run's database. The seed
of the kill moments is printed; set PNEUMO_SIGKILL_SEED to replay one.
"""

from __future__ import annotations

import os
import random
from pathlib import Path

from helpers.durability import KILLED_CAMPAIGN, campaign_process, kill_campaign, kill_moments, timed_campaign
from helpers.processes import emulator_process

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.store import RunStore

KILLS = 10
"""Kills drawn over the whole campaign, and as many again over a recording window."""
MAX_LOSS_TICKS = 20
"""0.2 s of device time at Ts = 0.01 s."""


def test_sigkill_at_any_moment_loses_at_most_0_2_s_of_device_time(tmp_path: Path) -> None:
    seed = int(os.environ.get("PNEUMO_SIGKILL_SEED", "0")) or random.SystemRandom().randrange(1, 2**31)
    print(f"SIGKILL test seed {seed} (PNEUMO_SIGKILL_SEED={seed} replays it)")
    rng = random.Random(seed)
    with emulator_process(("--tcp", "0"), seed=2) as info:
        url = info["tcp"]
        span_s, first_s, report_s = timed_campaign(
            ["run", str(KILLED_CAMPAIGN), "--port", url, "--out", str(tmp_path / "ref")]
        )
        window_s = (report_s - first_s) / 2  # about one run's share of the reference's wall time
        kills = [
            kill_campaign(url, tmp_path / f"kill{k}", at_s, after_window_opens=window)
            for k, (window, at_s) in enumerate(kill_moments(rng, KILLS, span_s, window_s))
        ]
        measured = [k.loss_ticks for k in kills if k.loss_ticks is not None]
        # a kill "in a window" may still land between two runs (a run ended early, the next not begun):
        # more kills in windows, drawn from the same seed, until half as many as drawn have measured a loss
        while len(measured) < KILLS // 2 and len(kills) < 3 * KILLS:
            kill = kill_campaign(url, tmp_path / f"kill{len(kills)}", rng.random() * window_s,
                                 after_window_opens=True)  # fmt: skip
            kills.append(kill)
            if kill.loss_ticks is not None:
                measured.append(kill.loss_ticks)
        print(f"kills over a {span_s:.1f} s campaign (None: no window open): {kills}")
        assert len(measured) >= KILLS // 2, kills  # the kills did land inside recording windows
        assert max(measured) <= MAX_LOSS_TICKS, kills
        out = tmp_path / f"kill{len(kills) - 1}"
        if (out / "campaign.toml").exists():  # the last killed campaign resumes to completion
            resumed = campaign_process("resume", str(out), "--port", url)
            assert resumed.wait(timeout=300) == 0, resumed.stderr.read() if resumed.stderr else ""
            results = ResultsDir.open(out)
            for run in load_campaign(KILLED_CAMPAIGN).runs():
                with RunStore.open(results.db_path(run)) as store:
                    assert [r.status for r in store.runs()] == ["completed"], run.key
