"""The one record specification and the record stream: a field added to the specification reaches the SQL
schema, the CSV export and the MQTT JSON with no other edit; a database of the previous schema still opens;
the store writes first and a view that raises stops nothing."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from bench.recording import RecordStream, RunRecorder
from bench.records import SAMPLE_FIELDS, Gap, Record, TelemetrySample, run_event, sample_from_wire
from bench.store import RunStore, SampleWriter, export_database_csv
from bench.store.schema import SAMPLE_COLUMNS
from protocol.messages import BoardSample

ROOT = Path(__file__).resolve().parents[2]
SCHEMA_1_DB = Path(__file__).with_name("data") / "run-schema1.db"

NEW_FIELD = """    RecordField(
        "pwm_magnitude",
        INT,
        "PWM",
        "Magnitude of the duty (a field added for the test).",
        source=lambda s, tick, seq: abs(s.pwm),
    ),
"""

PROBE = r"""
import json, sqlite3, sys, csv
from pathlib import Path
from bench.records import sample_from_wire
from bench.store import RunStore, SampleWriter, export_database_csv
from bench.mqtt.payloads import TelemetryBatch, encode_telemetry
from protocol.messages import BoardSample

out = Path(sys.argv[1])
db = out / "run.db"
sample = sample_from_wire(BoardSample(0x10, 12_000, -12, -87, 12_000, 2, 0x21, 0), 500, 7)
with RunStore.create(db) as store:
    run_id = store.start_run("probe", {}, tick_s=0.01, start_tick=500)
    with SampleWriter(db, run_id, tick_s=0.01, start_tick=500) as writer:
        writer.add(sample)
    store.finish_run(run_id, "completed")
    stored = store.samples(run_id)[0]._asdict()
columns = [row[1] for row in sqlite3.connect(db).execute("PRAGMA table_info(samples)")]
(csv_path,) = [p for p in export_database_csv(db, out / "csv") if p.name == "run-run1.csv"]
with csv_path.open() as fh:
    header, row = list(csv.reader(fh))
mqtt = json.loads(encode_telemetry(TelemetryBatch("lab", 0x10, 0, 0, (sample,))))["samples"][0]
print(json.dumps({"columns": columns, "stored": stored, "csv": dict(zip(header, row)), "mqtt": mqtt}))
"""


def test_a_field_added_to_the_specification_reaches_sql_csv_and_mqtt(tmp_path: Path) -> None:
    copy = tmp_path / "pkg"
    for package in ("protocol", "bench", "emulator"):
        shutil.copytree(ROOT / package, copy / package, ignore=shutil.ignore_patterns("__pycache__"))
    records = copy / "bench" / "records.py"
    text = records.read_text()
    anchor = ')\n"""A telemetry sample: one board\'s state at one device tick."""'
    assert text.count(anchor) == 1
    records.write_text(text.replace(anchor, NEW_FIELD + anchor))  # the one edit
    out = tmp_path / "out"
    out.mkdir()
    env = {**os.environ, "PYTHONPATH": str(copy)}
    result = subprocess.run(
        [sys.executable, "-c", PROBE, str(out)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp_path,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    seen = json.loads(result.stdout)
    assert seen["columns"][-1] == "pwm_magnitude" and seen["columns"][:-1] == list(SAMPLE_COLUMNS)
    assert seen["stored"]["pwm_magnitude"] == 87
    assert seen["csv"]["pwm_magnitude"] == "87"
    assert seen["mqtt"]["pwm_magnitude"] == 87


def test_every_field_the_board_sends_is_stored() -> None:
    board_sample = BoardSample(0x11, 9_876, 40, -255, -5_000, 3, 0x23, 0x04)
    sample = sample_from_wire(board_sample, 1234, 201)
    assert (sample.faults, sample.seq, sample.status, sample.mode) == (0x04, 201, 0x23, 3)
    assert {"faults", "seq"} <= set(SAMPLE_COLUMNS)
    assert [f.name for f in SAMPLE_FIELDS] == [c for c in SAMPLE_COLUMNS if c not in ("run_id", "time_s")]


def test_a_database_of_the_previous_schema_opens_and_reads_unchanged(tmp_path: Path) -> None:
    db = tmp_path / "old.db"
    shutil.copy(SCHEMA_1_DB, db)
    before = hashlib.sha256(db.read_bytes()).hexdigest()
    with RunStore.open(db) as store:
        assert store.schema == 1
        (info,) = store.runs()
        assert info.completed and info.start_tick == 1000 and info.metadata["run"]["kind"] == "position_step"
        samples = store.samples(info.run_id)
        assert len(samples) == 17 and samples[0].position_mm == 100.0 and samples[0].time_s == 0.0
        assert samples[0].faults is None and samples[0].seq is None  # schema 1 did not keep them
        (gap,) = store.gaps(info.run_id)  # two rows of one range (link, consumer) read as one gap
        assert (gap.first_tick, gap.last_tick, gap.link_lost, gap.dropped) == (1005, 1007, 2, 1)
        assert store.events(info.run_id) == []
        with pytest.raises(Exception, match="read only"):
            store.start_run("more", {}, tick_s=0.01)
    files = export_database_csv(db, tmp_path / "csv")
    assert len(files) == 3 and (tmp_path / "csv" / "old-run1.csv").read_text().count("\n") == 18
    with pytest.raises(Exception, match="schema 1, which this bench reads but does not write"):
        RunStore.create(db)
    assert hashlib.sha256(db.read_bytes()).hexdigest() == before
    assert sqlite3.connect(db).execute("SELECT COUNT(*) FROM samples").fetchone()[0] == 17


def _sample(tick: int, gap: Gap | None = None) -> TelemetrySample:
    return TelemetrySample(0x10, tick, tick * 0.1, 1.0, 5, 50.0, 2, 1, 0, tick % 256, gap)


def test_the_store_writes_first_and_a_view_that_raises_stops_nothing(tmp_path: Path) -> None:
    db = tmp_path / "run.db"
    seen: list[Record] = []
    stored_when_seen: list[int] = []
    stream = RecordStream()

    def broken_view(record: Record) -> None:
        raise RuntimeError("the view is broken")

    stream.subscribe(broken_view, "broken")
    stream.subscribe(seen.append, "good")
    with RunStore.create(db) as store:
        run_id = store.start_run("step", {}, tick_s=0.01, start_tick=100)
        writer = SampleWriter(db, run_id, tick_s=0.01, start_tick=100)
        original_add = writer.add

        def add_and_note(sample: TelemetrySample) -> None:
            original_add(sample)
            stored_when_seen.append(sample.tick)

        writer.add = add_and_note  # type: ignore[method-assign]
        recorder = RunRecorder(writer, stream, start_tick=100, end_tick=110)
        recorder.event(run_event("experiment_started", experiment="step", boards=[0x10]))
        done = [recorder.offer(_sample(t)) for t in range(95, 105)]
        done += [
            recorder.offer(_sample(t, Gap(0x10, 105, 106, 2, 0) if t == 107 else None))
            for t in (107, 108, 109)
        ]
        writer.close()
        assert done[-1] is True and not any(done[:-1])
        assert [s.tick for s in store.samples(run_id)] == [*range(100, 105), 107, 108, 109]
        assert [(g.first_tick, g.last_tick, g.link_lost) for g in store.gaps(run_id)] == [(105, 106, 2)]
        assert [e.event for e in store.events(run_id)] == ["experiment_started"]
    samples = [r for r in seen if isinstance(r, TelemetrySample)]
    assert [s.tick for s in samples] == [*range(100, 105), 107, 108, 109]
    assert stored_when_seen == [s.tick for s in samples]  # each was in the writer before any view saw it
    assert stream.errors == {"broken": 9, "good": 0}
    assert recorder.counts.samples == 8 and recorder.counts.lost_samples == 2


def test_a_gap_reaching_into_the_window_is_cut_at_its_start() -> None:
    class Writer:
        def __init__(self) -> None:
            self.samples: list[TelemetrySample] = []

        def add(self, sample: TelemetrySample) -> None:
            self.samples.append(sample)

        def add_gap(self, gap: Gap) -> None:
            raise AssertionError("no lone gap here")

        def add_event(self, event: object) -> None:
            raise AssertionError("no event here")

    writer = Writer()
    recorder = RunRecorder(writer, None, start_tick=100, end_tick=200)
    recorder.offer(_sample(103, Gap(0x10, 97, 102, 5, 1)))
    (sample,) = writer.samples
    assert sample.gap == Gap(0x10, 100, 102, 2, 1)  # 3 ticks inside the window: the drop counted first
    assert recorder.counts.lost_samples == 3
