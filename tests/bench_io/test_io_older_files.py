"""Results folders, run databases and sweep traces written before the record descriptor and the renames still
open: ``campaign report``, ``campaign resume``, ``export``, the runs viewer and RunData read them, and a
sweep's traces kept then are read beside new ones.

The fixtures were written by main fb96194 (``tests/fixtures/main-fb96194``: the results folder of
``campaign run`` on its own ``campaign.toml``, its two run databases, without the rebuilt report, figures and
CSV; ``tests/fixtures/main-fb96194-sweep``: the kept trace of a one-point sweep on it). Their databases
hold no descriptor, and their metadata counts a run's losses as ``lost``; their traces have six columns
with ``pwm`` a float."""

from __future__ import annotations

import csv
import hashlib
import json
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from starlette.testclient import TestClient

from bench.cli import main
from bench.dashboard.app import DashboardApp
from bench.dashboard.hub import DashboardHub
from bench.dashboard.runs import PLOTTED
from bench.dashboard.security import Guard, HttpAddress
from bench.records import STORED_SAMPLE_FIELDS, descriptor
from bench.report.runs import load_run
from bench.store import RunStore
from bench.store.schema import SAMPLE_COLUMNS

FIXTURES = Path(__file__).resolve().parents[1] / "fixtures"
RESULTS = FIXTURES / "main-fb96194"
SWEEP = FIXTURES / "main-fb96194-sweep"
TOKEN = "older-files-token-0123456789"
SAMPLES_PER_RUN = 100


@pytest.fixture
def older(tmp_path: Path) -> Path:
    """A copy of the results folder main wrote (a command may add files to it)."""
    return Path(shutil.copytree(RESULTS, tmp_path / "older"))


def databases(folder: Path) -> list[Path]:
    return sorted((folder / "runs").glob("*/*.db"))


def digests(folder: Path) -> dict[str, str]:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in databases(folder)}


def test_the_fixture_predates_the_descriptor_and_a_new_database_keeps_it(older: Path, tmp_path: Path) -> None:
    for db in databases(older):
        with RunStore.open(db) as store:
            assert store.descriptor() is None
            (info,) = store.runs()
            assert info.metadata["counts"] == {"gaps": 0, "lost": 0, "samples": SAMPLES_PER_RUN}
    with RunStore.create(tmp_path / "new.db") as store:
        assert store.descriptor() == json.loads(json.dumps(descriptor()))


def test_campaign_report_rebuilds_the_report_of_an_older_folder(older: Path) -> None:
    assert main(["campaign", "report", str(older)]) == 0
    summary = json.loads((older / "summary.json").read_text())
    runs = summary["runs"]
    assert set(runs) == {"simulation/pstep/r1", "experiment/pstep/r1"} and summary["unreadable"] == []
    for run in runs.values():
        assert run["status"] == "completed" and run["samples"] == SAMPLES_PER_RUN and run["lost_samples"] == 0
        assert "error" not in run and run["steps"][0]["reference"] == 70.0 and run["stroke"]["ok"]
        assert run["db"].startswith(str(older))  # read from the folder, not the paths main wrote in it
    report = (older / "report.md").read_text()
    for column in ("simulation", "experiment"):  # the runs table: each run with its summary line
        line = next(x for x in report.splitlines() if x.startswith(f"| {column}/pstep/r1 |"))
        assert "| completed | 100 | 0 | ok (" in line and "1 step(s); first: rise" in line
    assert (older / "figures" / "fig_position_step.png").is_file()


def test_campaign_resume_of_a_finished_older_folder_runs_nothing_and_keeps_its_databases(older: Path) -> None:
    before = digests(older)
    assert main(["campaign", "resume", str(older)]) == 0
    assert digests(older) == before
    assert not list((older / "runs").glob("*/*.interrupted-*.db"))


def test_export_writes_every_column_an_older_database_holds(older: Path, tmp_path: Path) -> None:
    db = older / "runs" / "experiment" / "pstep.r1.db"
    assert main(["export", "--csv", str(db), "--out", str(tmp_path / "csv")]) == 0
    with (tmp_path / "csv" / "pstep.r1-run1.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == SAMPLE_COLUMNS
    with sqlite3.connect(db) as conn:
        stored = conn.execute(f"SELECT {', '.join(SAMPLE_COLUMNS)} FROM samples ORDER BY tick").fetchall()
    assert len(rows) - 1 == len(stored) == SAMPLES_PER_RUN
    assert [[float(v) for v in row] for row in rows[1:]] == [[float(v) for v in row] for row in stored]


def test_run_data_of_an_older_database_holds_every_stored_field(older: Path) -> None:
    run = load_run(older / "runs" / "experiment" / "pstep.r1.db")
    assert set(run.samples) == {f.name for f in STORED_SAMPLE_FIELDS}
    assert run.time_s.size == SAMPLES_PER_RUN and run.time_s[0] == 0.0
    assert np.all(np.isfinite(run.position_mm)) and run.position_mm[0] == pytest.approx(100.0, abs=1.0)
    assert run.mode.dtype == np.int64 and set(run.mode.tolist()) == {2}
    assert run.lost_samples == 0 and run.completed


def test_the_runs_viewer_lists_and_draws_an_older_folder(older: Path) -> None:
    app = DashboardApp(DashboardHub(), Guard(TOKEN, HttpAddress("127.0.0.1", 8050)), runs_path=str(older))
    with TestClient(app.app, base_url="http://127.0.0.1:8050") as c:
        listing = c.get("/api/runs", params={"token": TOKEN}).json()
        assert listing["unreadable"] == [] and len(listing["runs"]) == 2
        for entry in listing["runs"]:
            assert entry["status"] == "completed" and entry["samples"] == SAMPLES_PER_RUN
            run = c.get(
                "/api/run", params={"token": TOKEN, "db": entry["db"], "run": entry["run_id"], "points": 1000}
            ).json()
            assert len(run["time_s"]) == SAMPLES_PER_RUN and not run["decimated"]
            offered = {f["name"] for f in run["fields"]}
            assert offered >= {f.name for f in PLOTTED if f.name != "setpoint"}
            assert all(v is not None for v in run["signals"]["position_mm"])
            query = {"token": TOKEN, "db": entry["db"], "run": entry["run_id"], "board": entry["boards"][0]}
            window = c.get("/api/csv", params={**query, "from_s": 0, "to_s": 0.5})
            assert window.status_code == 200, window.text
            lines = window.text.splitlines()
            assert tuple(lines[0].split(",")) == SAMPLE_COLUMNS and len(lines) == 1 + 51


def test_traces_kept_by_main_are_read_beside_new_ones(tmp_path: Path) -> None:
    from bench.sweep.store import RowStore, read_traces  # pyarrow: the sweep extra, in the test extra

    folder = Path(shutil.copytree(SWEEP, tmp_path / "sweep"))
    (old_id,) = [p.name.split("=", 1)[1] for p in (folder / "traces").iterdir()]
    store = RowStore.open(folder, {}, [])
    n = 5
    new = {f.name: np.arange(n, dtype=float) for f in STORED_SAMPLE_FIELDS if f.name != "board"}
    store.write_trace("feedbeef00", {"pstep": new})
    traces = read_traces(folder)
    assert traces.schema.field("pwm").type == "double" and traces.schema.field("seq").type == "int64"
    old = read_traces(folder, old_id)
    assert old.num_rows == 100 and set(old.column("seq").to_pylist()) == {None}
    assert traces.num_rows == 100 + n
    fresh = read_traces(folder, "feedbeef00")
    assert fresh.column("seq").to_pylist() == list(range(n))
