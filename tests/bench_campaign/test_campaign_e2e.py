"""A short campaign end to end on the built-in emulator (real subprocess, real pty, real store), and a
campaign killed with SIGKILL mid-run, then resumed."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import run_campaign
from bench.report.runs import load_run
from bench.store import RunStore, file_sha256

REPO = Path(__file__).resolve().parents[2]

SHORT = """
[campaign]
name = "short"
seed = 3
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
columns = ["experiment"]
plant_params = { mechanics = { mounting = "vertical" } }
target_mm = 100.0
ks_n_per_mm = 1.0
apply_s = 1.0
remove_s = 3.0
duration_s = 4.0
settle_s = 1.0
"""


@pytest.fixture(scope="module")
def short_campaign(tmp_path_factory: pytest.TempPathFactory):
    root = tmp_path_factory.mktemp("short")
    path = root / "short.toml"
    path.write_text(SHORT)
    spec = load_campaign(path)
    results = ResultsDir.create(root / "out", spec, None)

    async def go():
        return await run_campaign(spec, results)

    import asyncio

    result = asyncio.run(go())
    return spec, results, result


def test_every_run_completes_with_every_sample(short_campaign) -> None:
    spec, results, result = short_campaign
    assert result.failures == []
    assert result.runs_done == len(spec.runs()) == 5
    for run in spec.runs():
        with RunStore.open(results.db_path(run)) as store:
            (info,) = store.runs()
            assert info.status == "completed"
            expected = round(run.plan().record.duration)
            assert store.sample_count(info.run_id) == expected
            ticks = [s.tick for s in store.iter_samples(info.run_id)]
            assert ticks == list(range(info.start_tick, info.start_tick + expected))
            assert store.gaps(info.run_id) == []
        assert list(results.csv_dir(run).glob(f"{run.file_stem}-run*.csv"))


def test_run_metadata_records_the_board_the_registers_and_the_campaign(short_campaign) -> None:
    spec, results, _ = short_campaign
    run = spec.runs()[0]
    with RunStore.open(results.db_path(run)) as store:
        meta = store.runs()[0].metadata
    board = meta["boards"]["0x10"]
    assert board["identity"]["simulated"] is True
    assert board["registers"]["CONTROL_LAW"] == 1 and board["registers"]["FORCE_LIMIT"] == 0
    assert "POSITION_KC1" in board["registers"] and "TICK" in board["registers"]
    assert meta["campaign"]["sha256"] == file_sha256(spec.path) == spec.sha256
    assert meta["run"]["key"] == "simulation/pstep/r1"
    assert meta["plant"] == "linear"


def test_steps_land_at_exactly_their_device_tick(short_campaign) -> None:
    spec, results, _ = short_campaign
    for run in spec.runs():
        data = load_run(results.db_path(run))
        if run.experiment.kind in ("position_step", "force_step"):
            first = int(np.argmax(data.setpoint != data.setpoint[0]))
            assert data.time_s[first] == pytest.approx(run.params["pre_s"], abs=1e-9)
        if run.experiment.kind == "compliance_mass":
            assert data.event_time("mass on") == pytest.approx(1.0, abs=1e-9)
            assert data.event_time("mass off") == pytest.approx(3.0, abs=1e-9)
            assert data.plant == "nonlinear"


def test_the_linear_plant_matches_the_independent_python_control_simulation(short_campaign) -> None:
    """The simulation column equals an independent python-control simulation within 1 %."""
    _, results, result = short_campaign
    summary = json.loads(result.report.summary.read_text())
    for table in ("table1", "table2"):
        sim = summary[table]["simulation"]
        for f in ("rise_s", "settling_s"):
            assert sim[f] == pytest.approx(sim["python_control"][f], rel=0.01), (table, f)
        assert sim["ess_pct"] < 1.0
    assert {"rise_s", "settling_s", "ess_pct"} <= set(summary["table1"]["experiment"])
    (row,) = summary["table3"]
    assert row["theory_mm"] == pytest.approx(3.0 * 9.81 / 1.0)
    assert row["peak_mm"] > 0.0  # the vertical plant sags under the mass
    assert (results.root / "report.html").exists()
    assert (results.root / "figures" / "fig18_deflection.png").exists()


# --- SIGKILL and resume -----------------------------------------------------------------------------------
KILLED = """
[campaign]
name = "killed"
[columns.experiment]
plant = "nonlinear"
[[experiment]]
name = "first"
kind = "position_step"
start_mm = 60.0
target_mm = 80.0
duration_s = 2.0
settle_s = 0.5
[[experiment]]
name = "long"
kind = "position_multistep"
start_mm = 80.0
levels_mm = [90.0, 110.0, 95.0, 120.0, 85.0, 115.0, 100.0, 125.0, 90.0, 110.0, 95.0, 120.0, 85.0, 115.0]
hold_s = 4.0
settle_s = 0.5
[[experiment]]
name = "last"
kind = "position_step"
start_mm = 100.0
target_mm = 80.0
duration_s = 2.0
settle_s = 0.5
"""


def _children(pid: int) -> list[int]:
    """Direct child processes of ``pid`` (from /proc)."""
    kids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            kids.append(int(entry.name))
    return kids


def _alive(pid: int) -> bool:
    """True while ``pid`` runs (a zombie waiting for its reaper counts as gone)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _bench(*args: str) -> list[str]:
    return [sys.executable, "-m", "bench.cli", "campaign", *args]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    return env


def test_a_campaign_killed_with_sigkill_keeps_its_samples_and_resumes(tmp_path: Path) -> None:
    path = tmp_path / "killed.toml"
    path.write_text(KILLED)
    out = tmp_path / "out"
    db = out / "runs" / "experiment" / "long.r1.db"
    proc = subprocess.Popen(
        _bench("run", str(path), "--out", str(out)),
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        cwd=tmp_path,
    )
    emulators: list[int] = []
    try:
        deadline = time.monotonic() + 120
        committed = 0
        while time.monotonic() < deadline and proc.poll() is None:
            emulators = sorted(set(emulators) | set(_children(proc.pid)))
            if db.exists():
                try:
                    with RunStore.open(db) as store:
                        runs = store.runs()
                        committed = store.sample_count(runs[0].run_id) if runs else 0
                except Exception:  # the file is being created
                    committed = 0
                if committed > 0:
                    break
            time.sleep(0.01)
        assert committed > 0, "the long run never committed samples before the deadline"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        assert emulators, "the bench started no emulator"
        gone_by = time.monotonic() + 20
        while time.monotonic() < gone_by and any(Path(f"/proc/{pid}").exists() for pid in emulators):
            time.sleep(0.05)
        # the launcher asks the kernel to stop the emulator when the bench dies: nothing is left behind
        assert not [pid for pid in emulators if _alive(pid)], "the emulator outlived the killed bench"
    finally:
        if proc.poll() is None:
            proc.kill()
        for pid in emulators:  # the emulator runs in its own session: stop what the killed bench left
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGTERM)

    with RunStore.open(db) as store:
        (info,) = store.runs()
        assert info.status == "started" and not info.completed  # it says it did not complete
        kept = store.samples(info.run_id)
        assert len(kept) >= committed
        ticks = [s.tick for s in kept]
        assert ticks == list(range(info.start_tick, info.start_tick + len(ticks)))  # nothing missing
        assert len(kept) < round(14 * 4.0 / 0.01)

    resumed = subprocess.run(
        _bench("resume", str(out), "--json"),
        env=_env(),
        capture_output=True,
        text=True,
        timeout=240,
        cwd=tmp_path,
    )
    assert resumed.returncode == 0, resumed.stderr
    last = json.loads(resumed.stdout.strip().splitlines()[-1])
    assert last["runs_skipped"] == 1 and last["runs_done"] == 2 and last["failures"] == []
    results = ResultsDir.open(out)
    spec = load_campaign(results.campaign_copy)
    assert all(results.completed(r) for r in spec.runs())
    with RunStore.open(db) as store:
        assert store.runs()[0].completed
    aside = db.with_name("long.r1.interrupted-1.db")
    with RunStore.open(aside) as store:  # the interrupted attempt is kept, with what it had committed
        (info,) = store.runs()
        assert info.status == "started" and store.sample_count(info.run_id) == len(kept)
    assert Path(last["report"]).exists()
