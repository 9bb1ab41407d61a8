"""A campaign of every experiment kind of the paper campaign over a link with a bit error rate of 1e-4 and
1 % of its bytes dropped, both ways: every run completes, its samples plus its counted gaps fill its window,
the faults really happened, and no write was applied twice (counted by the emulator's bridge)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from helpers.processes import emulator_process

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import run_campaign
from bench.client import BoardClient
from bench.experiments.catalog import KINDS
from bench.store import RunStore
from protocol.constants import BRIDGE_ADDRESS

DROP_PPM = 10_000
BER_PPM = 100
COUNTERS = ("CRC_ERRORS", "FRAMING_ERRORS", "WRITES_SERVED", "RETRIES_ANSWERED")

EVERY_KIND = """
[campaign]
name = "faulty"
seed = 5
[columns.experiment]
plant = "nonlinear"
registers = { PWM_DEADZONE = 40, POSITION_DEADBAND = 0.05 }
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 100.0
target_mm = 130.0
pre_s = 0.3
duration_s = 1.0
settle_s = 0.5
[[experiment]]
name = "psweep"
kind = "position_step_sweep"
step_mm = -20.0
pre_s = 0.3
duration_s = 1.0
settle_s = 0.5
[[experiment]]
name = "pmulti"
kind = "position_multistep"
start_mm = 90.0
levels_mm = [110.0, 95.0]
hold_s = 0.6
pre_s = 0.2
settle_s = 0.5
[[experiment]]
name = "fstep"
kind = "force_step"
clamp_mm = 30.0
target_n = 40.0
pre_s = 0.3
duration_s = 1.0
settle_s = 0.5
[[experiment]]
name = "fsweep"
kind = "force_step_sweep"
clamp_mm = 30.0
step_n = -30.0
pre_s = 0.3
duration_s = 1.0
settle_s = 0.5
[[experiment]]
name = "fmulti"
kind = "force_multistep"
clamp_mm = 30.0
levels_n = [20.0, 40.0]
hold_s = 0.6
pre_s = 0.2
settle_s = 0.5
[[experiment]]
name = "comp"
kind = "compliance"
start_mm = 80.0
target_mm = 100.0
ks_n_per_mm = 1.0
pre_s = 0.3
duration_s = 1.0
settle_s = 0.5
[[experiment]]
name = "mass"
kind = "compliance_mass"
target_mm = 100.0
ks_n_per_mm = 1.0
apply_s = 0.3
remove_s = 0.8
duration_s = 1.2
settle_s = 0.5
[[experiment]]
name = "square"
kind = "ident_square"
start_mm = 100.0
period_s = 0.4
amplitude_pwm = 255
burst_periods = 1
recenter_s = 0.3
duration_s = 1.2
settle_s = 0.5
[[experiment]]
name = "prbs"
kind = "ident_prbs"
clamp_mm = 30.0
duration_s = 1.0
settle_s = 0.5
"""


async def _counters(url: str, faults: tuple[int, int] | None) -> dict[str, int]:
    async with await BoardClient.connect(url) as client:
        if faults is not None:
            await client.set_link_faults(drop_ppm=faults[0], ber_ppm=faults[1])
        return await client.read_raw(BRIDGE_ADDRESS, COUNTERS)


def test_every_kind_completes_over_a_noisy_lossy_link(tmp_path: Path) -> None:
    path = tmp_path / "faulty.toml"
    path.write_text(EVERY_KIND)
    spec = load_campaign(path)
    paper = load_campaign(Path(__file__).resolve().parents[2] / "campaigns" / "paper.toml")
    assert {e.kind for e in spec.experiments} == {e.kind for e in paper.experiments} <= set(KINDS)
    vertical = tmp_path / "vertical.json"  # the mass experiment needs gravity along the rod
    vertical.write_text(json.dumps({"kind": "nonlinear", "mechanics": {"mounting": "vertical"}}))
    results = ResultsDir.create(tmp_path / "out", spec, None)
    with emulator_process(("--tcp", "0", "--plant-params", str(vertical)), seed=4) as info:
        url = info["tcp"]
        before = asyncio.run(_counters(url, (DROP_PPM, BER_PPM)))
        result = asyncio.run(run_campaign(spec, results, port=url))
        after = asyncio.run(_counters(url, None))
    assert result.failures == [] and result.runs_done == len(spec.runs())
    # the faults happened: damaged frames reached the bridge, and the host had to retry
    assert after["CRC_ERRORS"] + after["FRAMING_ERRORS"] > before["CRC_ERRORS"] + before["FRAMING_ERRORS"]
    assert result.link["retries"] > 0 and after["RETRIES_ANSWERED"] > before["RETRIES_ANSWERED"]
    # every write the bridge served is one the host sent once: served = answered (+ those whose every reply
    # was lost); a retry served again would make the bridge count more
    served = after["WRITES_SERVED"] - before["WRITES_SERVED"]
    answered = result.link["writes_answered"]
    assert 0 <= served - answered <= result.link["writes_unanswered"], (served, result.link)
    lost_total = 0
    for run in spec.runs():
        with RunStore.open(results.db_path(run)) as store:
            (info_,) = store.runs()
            assert info_.status == "completed", run.key
            samples = store.sample_count(info_.run_id)
            lost = sum(g.lost_samples for g in store.gaps(info_.run_id))
        assert samples > 0, run.key
        assert samples + lost == run.plan().record.duration, run.key
        lost_total += lost
    assert lost_total > 0  # telemetry frames were lost too, and counted as gaps
