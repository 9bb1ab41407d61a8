"""A sweep on the C builds (``sweep run --firmware c --plant-impl c``), from the installed command: every task
runs on them, the manifest, the report and the summary say so, and the figures agree with the Python
builds' within what the C plant's agreement allows."""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from sweep_helpers import child_env, sweep_file

from bench.sweep.layout import SweepDir
from bench.sweep.rows import STATUS_COMPLETED
from bench.sweep.store import read_rows
from bench.sweep.tasks import FIRMWARE_TARGETS, TaskSpec, _wrong_build

POINTS = """
sampler = "grid"
seed = 5
[[parameter]]
name = "plant.friction.viscous_n_s_m"
values = [90.0, 150.0]
[[criterion]]
metric = "pstep.overshoot_pct"
max = 20.0
"""


def sweep(folder: Path, *builds: str) -> tuple[Path, dict[str, Any], list[dict[str, Any]]]:
    """``pneumo-bench sweep run`` on the two points with ``builds`` options: (directory, --json summary,
    rows by point)."""
    folder.mkdir()
    out = folder / "out"
    argv = ["pneumo-bench", "sweep", "run", str(sweep_file(folder, POINTS, name="builds"))]
    argv += [*builds, "--workers", "2", "--out", str(out), "--json"]
    done = subprocess.run(argv, capture_output=True, text=True, env=child_env(), timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    rows = sorted(read_rows(out).to_pylist(), key=lambda r: r["index"])
    return out, json.loads(done.stdout.splitlines()[-1]), rows


def test_a_sweep_on_the_c_builds_runs_every_task_on_them_and_says_so(tmp_path: Path) -> None:
    out, summary, rows = sweep(tmp_path / "c", "--firmware", "c", "--plant-impl", "c")
    assert summary["statuses"] == {"completed": 2, "failed": 0, "timeout": 0}
    # a completed task is one whose board reported the C firmware's FIRMWARE_TARGET (see the last test)
    assert [r["status"] for r in rows] == [STATUS_COMPLETED] * 2
    manifest = SweepDir.open(out).manifest()
    assert (manifest["firmware"], manifest["plant_impl"]) == ("c", "c")
    assert "(c build), plant integrated by the c implementation" in (out / "report.md").read_text()
    written = json.loads((out / "summary.json").read_text())
    assert (written["firmware"], written["plant_impl"]) == ("c", "c")

    py_out, py_summary, py_rows = sweep(tmp_path / "python")
    assert py_summary["statuses"]["completed"] == 2
    assert SweepDir.open(py_out).manifest()["plant_impl"] == "python"
    # other builds, other tasks: a resume of one never takes the other's rows
    assert {r["task_id"] for r in rows}.isdisjoint(r["task_id"] for r in py_rows)
    for c_row, py_row in zip(rows, py_rows, strict=True):
        assert c_row["param.plant.friction.viscous_n_s_m"] == py_row["param.plant.friction.viscous_n_s_m"]
        for name in ("pstep.rise_s", "pstep.settling_s", "pstep.overshoot_pct", "pstep.rms_error"):
            a, b = c_row[f"metric.{name}"], py_row[f"metric.{name}"]
            assert (math.isnan(a) and math.isnan(b)) or a == pytest.approx(b, rel=0.05, abs=0.02), name


def test_a_task_whose_board_is_another_build_is_told_so() -> None:
    python_board = {"FIRMWARE_TARGET": float(FIRMWARE_TARGETS["python"])}
    run = SimpleNamespace(key="experiment/pstep", registers=python_board)

    task = TaskSpec("id", 0, 1, (), {}, (), (), 60.0, "none", "code", "", firmware="c", plant_impl="c")
    assert _wrong_build(task, [run]) == (  # type: ignore[list-item]
        "experiment/pstep: the board reports FIRMWARE_TARGET PYTHON, the sweep asked for the c build"
    )
    python_task = TaskSpec("id", 0, 1, (), {}, (), (), 60.0, "none", "code", "")
    assert _wrong_build(python_task, [run]) == ""  # type: ignore[list-item]
