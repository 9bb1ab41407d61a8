"""A window of requests in flight changes how fast a campaign runs, not what it records: the same short
campaign on the built-in emulator with a window of 1 and of several gives the same summary.json and the
same samples, and the windowed one did keep several requests in flight."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import REQUEST_WINDOW, CampaignResult, run_campaign
from bench.store import RunStore

WINDOWED = """
[campaign]
name = "windowed"
seed = 5
[columns.simulation]
plant = "linear"
registers = { FORCE_LIMIT = 0 }
[columns.experiment]
plant = "nonlinear"
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 80.0
target_mm = 140.0
pre_s = 0.5
duration_s = 2.0
settle_s = 1.0
[[experiment]]
name = "fstep"
kind = "force_step"
columns = ["experiment"]
clamp_mm = 100.0
target_n = 60.0
pre_s = 0.5
duration_s = 1.5
settle_s = 1.0
"""


def _campaign(root: Path, window: int) -> tuple[ResultsDir, CampaignResult]:
    path = root / "windowed.toml"
    path.write_text(WINDOWED)
    spec = load_campaign(path)
    results = ResultsDir.create(root / f"window-{window}", spec, None)
    return results, asyncio.run(run_campaign(spec, results, window=window))


@pytest.fixture(scope="module")
def both(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("window")
    return _campaign(root, 1), _campaign(root, REQUEST_WINDOW)


def _volatile_free(value: object) -> object:
    """summary.json without what differs between any two runs of one campaign (wall times, paths)."""
    if isinstance(value, dict):
        return {
            k: _volatile_free(v) for k, v in value.items() if "wall" not in k and k not in ("path", "dir")
        }
    if isinstance(value, list):
        return [_volatile_free(v) for v in value]
    if isinstance(value, str) and "window-" in value:
        return value.split("window-", 1)[1].split("/", 1)[-1]
    return value


def _samples(results: ResultsDir) -> dict[str, list[tuple[object, ...]]]:
    out: dict[str, list[tuple[object, ...]]] = {}
    for db in sorted(results.root.rglob("*.db")):
        with RunStore.open(db) as store:
            for info in store.runs():
                key = f"{db.relative_to(results.root)}#{info.run_id}"
                # every field but the frame's sequence number: in lockstep the bridge sends the ticks it
                # batches (TELEMETRY_BATCH) when the host's credit runs out, which depends on when the
                # grants arrive, so the frames are numbered differently while every sample is the same
                out[key] = [tuple(s._replace(seq=None)) for s in store.iter_samples(info.run_id)]
    return out


def test_the_windowed_client_kept_several_requests_in_flight(both) -> None:
    (_, serial), (_, windowed) = both
    assert serial.link["overlapped"] == 0
    assert windowed.link["overlapped"] >= 20
    assert serial.failures == windowed.failures == []


def test_summary_and_samples_are_the_same_with_a_window_of_1_and_of_several(both) -> None:
    (serial_dir, serial), (windowed_dir, windowed) = both
    assert serial.runs_done == windowed.runs_done == 3
    one = json.loads((serial_dir.root / "summary.json").read_text())
    many = json.loads((windowed_dir.root / "summary.json").read_text())
    assert _volatile_free(one) == _volatile_free(many)
    samples_one, samples_many = _samples(serial_dir), _samples(windowed_dir)
    assert samples_one.keys() == samples_many.keys() and len(samples_one) == 3
    for key, rows in samples_one.items():
        assert rows and rows == samples_many[key], key
