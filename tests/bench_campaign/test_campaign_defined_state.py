"""Every run starts from the same state: an experiment gives the same samples alone and inside a campaign,
and a mass experiment on a horizontally mounted cylinder is refused before anything moves (exit 2)."""

from __future__ import annotations

import asyncio
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import run_campaign
from bench.experiments.hands import MountingError
from bench.report.runs import load_run

HEAD = """
[campaign]
name = "order"
seed = 7
[columns.experiment]
plant = "nonlinear"
registers = { PWM_DEADZONE = 40, POSITION_DEADBAND = 0.05 }
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
"""

COMPLIANCE = """
[[experiment]]
name = "comp"
kind = "compliance"
start_mm = 60.0
target_mm = 110.0
ks_n_per_mm = 0.5
pre_s = 0.5
duration_s = 3.0
settle_s = 1.0
"""

BEFORE = """
[[experiment]]
name = "fstep"
kind = "force_step"
clamp_mm = 30.0
target_n = 70.0
pre_s = 0.5
duration_s = 2.0
settle_s = 1.0
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 150.0
target_mm = 40.0
pre_s = 0.5
duration_s = 2.0
settle_s = 1.0
"""

MASS_HORIZONTAL = """
[[experiment]]
name = "mass"
kind = "compliance_mass"
target_mm = 100.0
ks_n_per_mm = 1.0
apply_s = 1.0
remove_s = 2.0
duration_s = 3.0
settle_s = 1.0
"""


def _run(tmp: Path, text: str) -> ResultsDir:
    tmp.mkdir(parents=True)
    path = tmp / "c.toml"
    path.write_text(text)
    spec = load_campaign(path)
    results = ResultsDir.create(tmp / "out", spec, None)
    result = asyncio.run(run_campaign(spec, results))
    assert result.failures == []
    return results


def _comp_samples(results: ResultsDir) -> np.ndarray:
    (db,) = (results.root / "runs" / "experiment").glob("comp*.db")
    run = load_run(db)
    return np.column_stack([run.position_mm, run.force_n, run.pwm, run.setpoint, run.mode])


def test_an_experiment_gives_the_same_samples_alone_and_after_others(tmp_path: Path) -> None:
    alone = _comp_samples(_run(tmp_path / "alone", HEAD + COMPLIANCE))
    inside = _comp_samples(_run(tmp_path / "inside", HEAD + BEFORE + COMPLIANCE))
    assert alone.shape == (300, 5)
    assert np.ptp(alone[:, 0]) > 20.0  # the rod moved towards the target
    np.testing.assert_array_equal(inside, alone)


def test_a_mass_on_a_horizontal_cylinder_is_refused_before_anything_runs(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(HEAD + COMPLIANCE + MASS_HORIZONTAL)
    spec = load_campaign(path)
    results = ResultsDir.create(tmp_path / "out", spec, None)
    with pytest.raises(MountingError, match="mounted horizontally"):
        asyncio.run(run_campaign(spec, results))
    # the whole column was refused up front: no run of it has a database, nothing moved
    assert not list((results.root / "runs").rglob("*.db"))


def test_the_command_line_exits_2_on_a_mass_experiment_with_a_horizontal_plant(tmp_path: Path) -> None:
    path = tmp_path / "c.toml"
    path.write_text(HEAD + MASS_HORIZONTAL)
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "bench", "campaign", "run", str(path), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2, done.stderr
    assert "mounted horizontally" in done.stderr and "mechanics.mounting" in done.stderr
    assert not list(out.rglob("*.db"))
