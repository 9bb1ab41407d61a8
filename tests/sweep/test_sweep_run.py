"""Sweeps end to end on real emulators: on the process pool, the same sweep on a real local Dask cluster,
resumed after the driver is SIGKILLed, a task that times out, tasks that raise; the worst case re-run alone
with the command the report prints."""

from __future__ import annotations

import math
import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest
from sweep_helpers import REPO, child_env, sweep_file

from bench.cli import main
from bench.sweep import sampling
from bench.sweep.executors import LocalPool
from bench.sweep.layout import SweepDir
from bench.sweep.rows import STATUS_COMPLETED, comparable
from bench.sweep.runner import prepare, run_sweep
from bench.sweep.spec import load_sweep
from bench.sweep.store import PART_PATTERN, read_rows, read_traces
from bench.sweep.tasks import TaskSpec, run_task

GRID = """
sampler = "grid"
seed = 11
[[parameter]]
name = "plant.friction.viscous_n_s_m"
values = [90.0, 150.0]
[[parameter]]
name = "gains.position.psi"
values = [0.95, 0.9]
[[criterion]]
metric = "pstep.settling_s"
max = 1.2
[[criterion]]
metric = "pstep.overshoot_pct"
max = 20.0
"""


def rows_by_id(directory: Path) -> dict[str, dict[str, Any]]:
    table = read_rows(directory).to_pylist()
    ids = [r["task_id"] for r in table]
    assert len(ids) == len(set(ids)), "a task has two rows"
    return {r["task_id"]: r for r in table}


def same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


@pytest.fixture(scope="module")
def pool_sweep(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The grid sweep run by the command line on a local pool of two processes: (sweep file, directory)."""
    folder = tmp_path_factory.mktemp("pool")
    path = sweep_file(folder, GRID, name="grid")
    out = folder / "out"
    assert main(["sweep", "run", str(path), "--workers", "2", "--out", str(out)]) == 0
    return path, out


def test_a_sweep_on_the_process_pool_records_one_row_per_point(pool_sweep: tuple[Path, Path]) -> None:
    path, out = pool_sweep
    spec = load_sweep(path)
    rows = sorted(rows_by_id(out).values(), key=lambda r: r["index"])
    assert [r["index"] for r in rows] == [0, 1, 2, 3]
    assert [(r["param.plant.friction.viscous_n_s_m"], r["param.gains.position.psi"]) for r in rows] == [
        (90.0, 0.95),
        (90.0, 0.9),
        (150.0, 0.95),
        (150.0, 0.9),
    ]
    assert [r["seed"] for r in rows] == list(sampling.task_seeds(11, 4))
    manifest = SweepDir.open(out).manifest()
    for r in rows:
        assert r["status"] == STATUS_COMPLETED and r["reason"] == "" and r["attempts"] == 1
        assert r["runs"] == r["runs_completed"] == r["run_attempts"] == 1
        assert r["device_s"] == pytest.approx(spec.task_device_s())
        assert r["samples"] == 180 and r["lost_samples"] == 0
        assert r["firmware_version"] == manifest["firmware_version"] != ""
        settling, overshoot = r["metric.pstep.settling_s"], r["metric.pstep.overshoot_pct"]
        expected = [
            label
            for label, ok in (
                ("pstep.settling_s <= 1.2", math.isfinite(settling) and settling <= 1.2),
                ("pstep.overshoot_pct <= 20", overshoot <= 20.0),
            )
            if not ok
        ]
        assert r["failed_criteria"] == expected and r["passed"] is (not expected)
    # the plant parameters reach the emulator: the responses differ, and the point that is the base
    # campaign's own (viscous 90, psi 0.95) gives exactly the nominal run's figures
    assert len({r["metric.pstep.rms_error"] for r in rows}) == 4
    nominal = manifest["nominal"]["metrics"]
    for name, value in nominal.items():
        assert same(rows[0][f"metric.{name}"], math.nan if value is None else value), name
    for name in ("report.md", "report.html", "summary.json"):
        assert (out / name).stat().st_size > 0
    assert list((out / "figures").glob("scatter_*.png"))


def test_the_worst_case_reruns_alone_with_the_command_the_report_prints(
    pool_sweep: tuple[Path, Path], tmp_path: Path
) -> None:
    import json

    _, out = pool_sweep
    summary = json.loads((out / "summary.json").read_text())
    worst = summary["worst"][0]
    assert f"`{worst['command']}`" in (out / "report.md").read_text()
    argv = shlex.split(worst["command"])
    assert argv[:3] == ["pneumo-bench", "campaign", "run"]
    assert main([*argv[1:], "--out", str(tmp_path / "rerun")]) == 0
    rerun = json.loads((tmp_path / "rerun" / "summary.json").read_text())
    step = rerun["runs"]["experiment/pstep/r1"]["steps"][0]
    row = rows_by_id(out)[worst["task_id"]]
    assert step["overshoot_pct"] == pytest.approx(row["metric.pstep.overshoot_pct"], abs=1e-9)
    assert step["rms_error"] == pytest.approx(row["metric.pstep.rms_error"], abs=1e-9)


def test_the_same_sweep_on_a_dask_cluster_gives_the_same_rows(
    pool_sweep: tuple[Path, Path], dask_scheduler: str, tmp_path: Path
) -> None:
    path, pool_out = pool_sweep
    out = tmp_path / "dask"
    assert main(["sweep", "run", str(path), "--scheduler", dask_scheduler, "--out", str(out)]) == 0
    pool_rows = rows_by_id(pool_out)
    dask_rows = rows_by_id(out)
    assert set(dask_rows) == set(pool_rows)
    for task_id, row in dask_rows.items():
        a, b = comparable(row), comparable(pool_rows[task_id])
        assert a.keys() == b.keys()
        assert all(same(a[k], b[k]) for k in a), task_id
    # they ran in the cluster's worker processes, not here
    assert all(row["worker"].split(":")[1] != str(os.getpid()) for row in dask_rows.values())
    assert "Dask cluster" in SweepDir.open(out).manifest()["sessions"][0]["executor"]


def test_a_sweep_whose_driver_is_killed_resumes_without_duplicate_or_corrupt_rows(tmp_path: Path) -> None:
    body = """
    sampler = "random"
    samples = 6
    seed = 5
    batch_rows = 1
    traces = "all"
    [[parameter]]
    name = "plant.friction.viscous_n_s_m"
    distribution = "uniform"
    low = 45.0
    high = 150.0
    """
    path = sweep_file(tmp_path, body, name="killed")
    out = tmp_path / "out"
    driver = subprocess.Popen(
        [sys.executable, "-m", "bench", "sweep", "run", str(path), "--workers", "1", "--out", str(out)],
        cwd=REPO,
        env=child_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while len([p for p in (out / "rows").glob("part-*.parquet")]) < 2:
            assert driver.poll() is None, driver.stderr.read().decode() if driver.stderr else ""
            assert time.monotonic() < deadline, "no rows written in time"
            time.sleep(0.05)
        driver.send_signal(signal.SIGKILL)
        driver.wait(10)
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
        driver.wait()
    files = sorted((out / "rows").iterdir())
    for f in files:
        if PART_PATTERN.match(f.name):
            assert pq.read_table(f).num_rows == 1  # every file whole
        else:
            assert f.name.startswith(".")  # at most a temporary file, which no reader sees
    before = rows_by_id(out)
    assert 2 <= len(before) < 6
    assert main(["sweep", "resume", str(out)]) == 0
    after = rows_by_id(out)
    spec = load_sweep(path)
    assert len(after) == spec.tasks == 6
    assert sorted(r["index"] for r in after.values()) == list(range(6))
    assert all(comparable(after[k]) == comparable(v) for k, v in before.items())
    assert all(r["status"] == STATUS_COMPLETED for r in after.values())
    for task_id, r in after.items():  # every kept trace whole, also one written just before the kill
        trace = read_traces(out, task_id)
        assert r["traces"] and trace.num_rows == r["samples"] == 180
        assert set(trace.column("run").to_pylist()) == {"pstep"}
    assert not [f for f in (out / "rows").iterdir() if not PART_PATTERN.match(f.name)]
    sessions = SweepDir.open(out).manifest()["sessions"]
    assert (
        len(sessions) == 2
        and "finished_at" not in sessions[0]
        and sessions[1]["tasks_to_run"] == 6 - len(before)
    )


def test_a_task_that_times_out_is_retried_once_and_recorded(tmp_path: Path) -> None:
    import psutil

    body = """
    sampler = "grid"
    timeout_s = 0.6
    [[parameter]]
    name = "plant.friction.viscous_n_s_m"
    values = [60.0, 120.0]
    """
    path = sweep_file(tmp_path, body, name="slow", experiment="plong")
    spec = load_sweep(path)
    directory = prepare(spec, tmp_path / "out")  # the nominal run has no timeout of its own to miss
    outcome = run_sweep(directory, lambda: LocalPool(1))
    assert outcome.statuses == {"completed": 0, "failed": 0, "timeout": 2}
    rows = rows_by_id(directory.root)
    for row in rows.values():
        assert row["status"] == "timeout" and row["attempts"] == 2 and row["runs_completed"] == 0
        assert "timeout_s = 0.6 s" in row["reason"] and "timeout_s = 0.6 s" in row["retry_reason"]
        assert row["passed"] is None and row["total_wall_s"] >= row["wall_s"] >= 0.6
    # the cancelled campaigns stopped their emulators (each ran on a plant file in its task's directory)
    left = [
        p.info["cmdline"]
        for p in psutil.process_iter(["cmdline"])
        if any(f"sweep-{task_id[:8]}-" in arg for task_id in rows for arg in p.info["cmdline"] or ())
    ]
    assert left == []


def flaky(task: TaskSpec, attempt: int) -> Any:
    """A task function that raises for point 1 (an exception escaping the function) and runs the others."""
    if task.index == 1:
        raise RuntimeError("boom in the task function")
    return run_task(task, attempt)


def test_tasks_that_raise_are_recorded_with_their_reason_and_the_sweep_goes_on(tmp_path: Path) -> None:
    body = """
    sampler = "grid"
    [[parameter]]
    name = "gains.position.psi"
    values = [0.95, 0.9, 0.4]
    """
    path = sweep_file(tmp_path, body, name="raises")
    spec = load_sweep(path)
    directory = prepare(spec, tmp_path / "out")
    outcome = run_sweep(directory, lambda: LocalPool(1, function=flaky))
    rows = {r["index"]: r for r in rows_by_id(directory.root).values()}
    assert outcome.recorded == 3 and outcome.statuses["completed"] == 1
    # psi 0.4: the designer refuses the design inside the task; deterministic, so not retried
    assert rows[2]["status"] == "failed" and rows[2]["attempts"] == 1
    assert rows[2]["reason"].startswith("campaign refused: gains.position: design refused")
    # the function itself raised: recorded as the executor's failure, with the exception
    assert rows[1]["status"] == "failed"
    assert rows[1]["reason"] == "executor: RuntimeError: boom in the task function"
    assert rows[0]["status"] == "completed" and rows[0]["metric.pstep.settling_s"] > 0
    # failed tasks keep their traces (the default policy); the refused one never ran, so it has none
    assert rows[0]["traces"] is False and rows[2]["traces"] is False
