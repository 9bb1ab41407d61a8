"""A campaign of every experiment kind of the paper campaign over a link with a bit error rate of 1e-4 and
1 % of its bytes dropped, both ways: every run completes, its samples plus its counted gaps fill its window,
the faults really happened, and no write was applied twice (counted by the emulator's bridge)."""

from __future__ import annotations

from pathlib import Path

from helpers.durability import EVERY_KIND_CAMPAIGN, fault_campaign, vertical_plant_file
from helpers.processes import ROOT, emulator_process

from bench.campaign.loader import load_campaign

DROP_PPM = 10_000
BER_PPM = 100


def test_every_kind_completes_over_a_noisy_lossy_link(tmp_path: Path) -> None:
    kinds = {e.kind for e in load_campaign(EVERY_KIND_CAMPAIGN).experiments}
    assert kinds == {e.kind for e in load_campaign(ROOT / "campaigns" / "paper.toml").experiments}
    with emulator_process(
        ("--tcp", "0", "--plant-params", str(vertical_plant_file(tmp_path))), seed=4
    ) as info:
        run = fault_campaign(info["tcp"], tmp_path / "out", DROP_PPM, BER_PPM)
    result, before, after = run.result, run.before, run.after
    assert result.failures == [] and result.runs_done == len(run.windows)
    # the faults happened: damaged frames reached the bridge, and the host had to retry
    assert after["CRC_ERRORS"] + after["FRAMING_ERRORS"] > before["CRC_ERRORS"] + before["FRAMING_ERRORS"]
    assert result.link["retries"] > 0 and after["RETRIES_ANSWERED"] > before["RETRIES_ANSWERED"]
    # every write the bridge served is one the host sent once: served = answered (+ those whose every reply
    # was lost); a retry served again would make the bridge count more
    served = after["WRITES_SERVED"] - before["WRITES_SERVED"]
    assert 0 <= served - result.link["writes_answered"] <= result.link["writes_unanswered"], (
        served,
        result.link,
    )
    for key, (status, window, samples, lost) in run.windows.items():
        assert status == "completed" and samples > 0, key
        assert samples + lost == window, key
    assert run.uncounted_lost == 0
    assert sum(lost for *_, lost in run.windows.values()) > 0  # telemetry was lost too, and counted
