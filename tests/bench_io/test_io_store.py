"""The run store: schema, batching writer, crash safety under SIGKILL, CSV export."""

from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bench.errors import StoreError, UsageError
from bench.records import Gap, TelemetrySample
from bench.store import RunStore, SampleWriter, export_database_csv, file_sha256, run_metadata

ROOT = Path(__file__).resolve().parents[2]
TICK_S = 0.01


def Sample(
    board: int,
    tick: int,
    *,
    position_mm: float = 10.0,
    force_n: float = -2.5,
    pwm: int = 40,
    gap: Gap | None = None,
) -> TelemetrySample:
    return TelemetrySample(board, tick, position_mm, force_n, pwm, 100.0, 2, 1, 0, tick % 256, gap)


def _new_run(tmp_path: Path, start_tick: int = 0) -> tuple[Path, RunStore, int]:
    db = tmp_path / "run.db"
    store = RunStore.create(db)
    run_id = store.start_run("step", {"k": 1}, tick_s=TICK_S, start_tick=start_tick)
    return db, store, run_id


def test_database_is_wal_and_run_starts_committed(tmp_path: Path) -> None:
    db, store, run_id = _new_run(tmp_path)
    other = sqlite3.connect(db)  # a second connection sees the run at once: it was committed
    assert other.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert other.execute("SELECT status FROM runs WHERE run_id = ?", (run_id,)).fetchone()[0] == "started"
    other.close()
    store.close()


def test_writer_commits_within_the_interval_without_more_samples(tmp_path: Path) -> None:
    db, store, run_id = _new_run(tmp_path)
    writer = SampleWriter(db, run_id, tick_s=TICK_S)
    writer.add(Sample(0x10, 5))
    deadline = time.monotonic() + 5.0
    while store.sample_count(run_id) == 0 and time.monotonic() < deadline:
        time.sleep(0.01)
    # committed by the writer's own timer, no flush or close asked for
    assert store.sample_count(run_id) == 1
    writer.close()
    store.close()


def test_samples_round_trip_with_device_time(tmp_path: Path) -> None:
    db, store, run_id = _new_run(tmp_path, start_tick=100)
    with SampleWriter(db, run_id, tick_s=TICK_S, start_tick=100) as writer:
        for tick in range(100, 110):
            writer.add(Sample(0x10, tick, position_mm=tick / 10, pwm=-tick))
        writer.add(Sample(0x11, 100, force_n=7.25))
    rows = store.samples(run_id, board=0x10)
    assert [r.tick for r in rows] == list(range(100, 110))
    assert rows[3].time_s == pytest.approx(0.03)
    assert rows[3].position_mm == pytest.approx(10.3)
    assert rows[3].pwm == -103
    assert store.boards(run_id) == [0x10, 0x11]
    assert store.samples(run_id, board=0x11)[0].force_n == 7.25
    store.close()


def test_gap_carried_by_a_sample_is_recorded_with_both_causes(tmp_path: Path) -> None:
    db, store, run_id = _new_run(tmp_path)
    with SampleWriter(db, run_id, tick_s=TICK_S) as writer:
        writer.add(Sample(0x10, 1))
        writer.add(Sample(0x10, 6, gap=Gap(0x10, 2, 5, link_lost=3, dropped=1)))
    (gap,) = store.gaps(run_id)
    assert (gap.first_tick, gap.last_tick, gap.link_lost, gap.dropped, gap.lost_samples) == (2, 5, 3, 1, 4)
    store.close()


def test_finish_run_records_status_and_refuses_twice(tmp_path: Path) -> None:
    _, store, run_id = _new_run(tmp_path)
    store.finish_run(run_id, "completed", extra_metadata={"samples": 0})
    info = store.run(run_id)
    assert info.status == "completed" and info.completed and info.ended_at is not None
    assert info.metadata == {"k": 1, "samples": 0}
    with pytest.raises(StoreError, match="already ended"):
        store.finish_run(run_id, "failed")
    with pytest.raises(UsageError, match="final run status"):
        store.finish_run(run_id, "started")
    store.close()


def test_bad_inputs_are_refused_by_name(tmp_path: Path) -> None:
    db, store, run_id = _new_run(tmp_path)
    with pytest.raises(UsageError, match="JSON"):
        store.start_run("x", {"bad": object()}, tick_s=TICK_S)
    with pytest.raises(UsageError, match="tick_s"):
        store.start_run("x", {}, tick_s=0)
    with pytest.raises(StoreError, match="no run 99"):
        SampleWriter(db, 99, tick_s=TICK_S)
    assert [r.run_id for r in store.runs()] == [run_id]  # nothing was added by the refused calls
    with pytest.raises(StoreError, match="does not exist"):
        RunStore.open(tmp_path / "missing.db")
    not_db = tmp_path / "notes.db"
    not_db.write_text("hello, this is not sqlite" * 100)
    with pytest.raises(StoreError, match="not a usable run database"):
        RunStore.open(not_db)
    plain = tmp_path / "plain.db"
    sqlite3.connect(plain).execute("CREATE TABLE t (x)").connection.close()
    with pytest.raises(StoreError, match="not a pneumo-bench run database"):
        RunStore.open(plain)
    store.close()


def test_closed_writer_refuses_samples(tmp_path: Path) -> None:
    db, store, run_id = _new_run(tmp_path)
    writer = SampleWriter(db, run_id, tick_s=TICK_S)
    writer.close()
    with pytest.raises(StoreError, match="closed"):
        writer.add(Sample(0x10, 1))
    store.close()


@pytest.mark.parametrize("kill_after_commits", [1, 4])
def test_sigkill_keeps_every_committed_sample_and_leaves_run_started(
    tmp_path: Path, kill_after_commits: int
) -> None:
    db = tmp_path / "crash.db"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    child = subprocess.Popen(
        [sys.executable, str(Path(__file__).with_name("crash_writer.py")), str(db)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert child.stdout is not None
    try:
        assert child.stdout.readline().startswith("run ")
        committed = 0
        for _ in range(kill_after_commits):
            line = child.stdout.readline()
            assert line.startswith("committed "), line
            committed = int(line.split()[1])
        child.send_signal(signal.SIGKILL)  # mid-stream: the writer keeps adding samples all the time
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL
    assert committed > 0
    with RunStore.open(db) as store:
        assert store.conn.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        (run,) = store.runs()
        assert run.status == "started" and not run.completed and run.ended_at is None
        count = store.sample_count(run.run_id)
        assert count >= committed
        ticks = [s.tick for s in store.samples(run.run_id)]
        assert ticks == list(range(count))  # a prefix of what was written, no holes


def test_export_writes_samples_gaps_and_metadata(tmp_path: Path) -> None:
    db, store, run_id = _new_run(tmp_path)
    with SampleWriter(db, run_id, tick_s=TICK_S) as writer:
        writer.add(Sample(0x10, 0, position_mm=1.25))
        writer.add(Sample(0x10, 3, position_mm=1.5, gap=Gap(0x10, 1, 2, link_lost=2, dropped=0)))
    store.close()
    out = tmp_path / "csv"
    files = export_database_csv(db, out)
    assert sorted(p.name for p in files) == ["run-run1-gaps.csv", "run-run1-meta.json", "run-run1.csv"]
    with (out / "run-run1.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert [(r["tick"], float(r["position_mm"])) for r in rows] == [("0", 1.25), ("3", 1.5)]
    with (out / "run-run1-gaps.csv").open() as fh:
        (gap,) = list(csv.DictReader(fh))
    assert (gap["first_tick"], gap["last_tick"], gap["link_lost"], gap["dropped"]) == ("1", "2", "2", "0")
    meta = json.loads((out / "run-run1-meta.json").read_text())
    assert meta["status"] == "started" and meta["interrupted"] is True and meta["samples"] == 2


def test_run_metadata_hashes_the_campaign_file(tmp_path: Path) -> None:
    campaign = tmp_path / "c.toml"
    campaign.write_text("[campaign]\nname = 'x'\n")
    meta = run_metadata(
        port="/dev/pts/9", boards={0x10: {"identity": {"board_id": 7}}}, campaign_path=campaign
    )
    assert meta["campaign"]["sha256"] == file_sha256(campaign)
    assert len(meta["campaign"]["sha256"]) == 64
    assert meta["boards"] == {"0x10": {"identity": {"board_id": 7}}}
    assert meta["port"] == "/dev/pts/9" and meta["package_version"]
    json.dumps(meta)  # storable as the runs table's JSON


def test_a_new_database_appears_whole_and_a_killed_creation_leaves_nothing(tmp_path: Path) -> None:
    from bench.store.connection import CREATING_SUFFIX

    db = tmp_path / "run.db"
    stale = tmp_path / f"run.db{CREATING_SUFFIX}"
    stale.write_bytes(b"half a database from a killed process")
    with RunStore.create(db) as store:
        assert store.runs() == []
    assert not stale.exists()  # the stale half was replaced by the new database and renamed into place
    with RunStore.open(db) as store:  # a reader finds a run database, never a file without tables
        assert store.runs() == []
