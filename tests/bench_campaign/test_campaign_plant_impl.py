"""``pneumo-bench campaign run FILE --plant-impl c`` as a user runs it: every built-in emulator integrates its
physical plant in C, campaign.json, each run's metadata and summary.json say so, and the samples and verdicts
are the Python plant's (bench.campaign.compare: every sample of every run, every verdict)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from helpers.processes import ENV, ROOT, bench_argv

from bench.campaign.compare import compare_results
from bench.errors import EmulatorStartError
from bench.launcher import launch_emulator
from bench.store import RunStore

CAMPAIGN = """
[campaign]
name = "plant-impl"
seed = 3
[columns.experiment]
plant = "nonlinear"
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 100.0
target_mm = 150.0
pre_s = 0.5
duration_s = 2.5
settle_s = 1.0
[[experiment]]
name = "fstep"
kind = "force_step"
clamp_mm = 100.0
target_n = 80.0
pre_s = 0.5
duration_s = 2.0
settle_s = 1.0
[[experiment]]
name = "mass"
kind = "compliance_mass"
plant_params = { mechanics = { mounting = "vertical" } }
target_mm = 100.0
ks_n_per_mm = 1.0
apply_s = 1.0
remove_s = 3.0
duration_s = 4.0
settle_s = 1.0
"""


@pytest.fixture(scope="module")
def both(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("plant-impl")
    campaign = root / "campaign.toml"
    campaign.write_text(CAMPAIGN)
    out = {}
    for impl in ("python", "c"):
        out[impl] = root / impl
        argv = bench_argv("campaign", "run", str(campaign), "--out", str(out[impl]), "--plant-impl", impl)
        done = subprocess.run(argv, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
    return out


def test_the_campaign_records_the_plant_implementation(both: dict[str, Path]) -> None:
    for impl, folder in both.items():
        assert json.loads((folder / "campaign.json").read_text())["plant_impl"] == impl
        summary = json.loads((folder / "summary.json").read_text())
        assert summary["campaign"]["plant_impl"] == impl and summary["campaign"]["firmware"] == "python"
        dbs = sorted((folder / "runs").glob("*/*.db"))
        assert len(dbs) == 3
        for db in dbs:
            with RunStore.open(db) as store:
                assert store.runs()[-1].metadata["plant_impl"] == impl, db


def test_the_c_plant_gives_the_python_plants_samples_and_verdicts(both: dict[str, Path]) -> None:
    agreement = compare_results(both["python"], both["c"])
    assert len(agreement.runs) == 3 and agreement.samples == 850
    assert agreement.position_share >= 0.999, agreement
    assert agreement.force_share >= 0.999, agreement
    assert agreement.verdicts > 10 and agreement.differing_verdicts == ()


def test_resume_keeps_the_plant_implementation(both: dict[str, Path]) -> None:
    argv = bench_argv("campaign", "resume", str(both["c"]), "--plant-impl", "python")
    done = subprocess.run(argv, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert "ran on the c plant: resume it on the same" in done.stderr


async def test_an_emulator_on_another_plant_impl_is_refused(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """What makes the recorded implementation true: the launcher checks the one each emulator reports."""
    from emulator import PLANT_IMPL_ENV

    monkeypatch.setenv(PLANT_IMPL_ENV, "c")
    handle = await launch_emulator(speed="max")
    try:
        assert handle.info["plant_impl"] == "c"
    finally:
        await handle.stop()
    with pytest.raises(EmulatorStartError, match="integrates its plant in 'python', not the 'c'"):
        await launch_emulator(speed="max", extra_args=["--plant-impl", "python"])
