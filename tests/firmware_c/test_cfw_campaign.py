"""The same campaign on the Python and the C firmware, run as a user runs it (``campaign run --firmware``):
every run's telemetry identical sample by sample, summary.json identical apart from the firmware it names
(scripts/compare_firmware.py, the script that compares the whole paper campaign the same way)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.processes import ENV, ROOT, bench_argv

pytestmark = pytest.mark.timeout(600)

CAMPAIGN = Path(__file__).with_name("equivalence_short.toml")


def test_the_c_firmware_gives_the_python_firmwares_campaign_sample_for_sample(tmp_path: Path) -> None:
    for firmware in ("python", "c"):
        done = subprocess.run(
            bench_argv("campaign", "run", str(CAMPAIGN), "--firmware", firmware,
                       "--out", str(tmp_path / firmware), "--json"),
            capture_output=True, text=True, env=ENV, timeout=500, check=False,
        )  # fmt: skip
        assert done.returncode == 0, done.stderr[-3000:]
    compare = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "compare_firmware.py"), str(tmp_path / "python"),
         str(tmp_path / "c"), "--json"],
        capture_output=True, text=True, env=ENV, timeout=120, check=False,
    )  # fmt: skip
    verdict = json.loads(compare.stdout.strip().splitlines()[-1])
    assert compare.returncode == 0 and verdict["identical"], compare.stdout[-3000:]
    assert verdict["samples"] > 3000 and verdict["differing_samples"] == 0
    assert verdict["databases"] == 7  # every run of both columns
    # the one difference: the firmware each column ran, target and build
    python, c = (json.loads((tmp_path / f / "summary.json").read_text())["firmware"] for f in ("python", "c"))
    for column in ("experiment", "simulation"):
        assert [e["target"] for e in python[column]] == ["python"]
        assert [e["target"] for e in c[column]] == ["c_host"]
        assert python[column][0]["build"] != c[column][0]["build"] and len(c[column][0]["build"]) == 8
