"""Min/max decimation (in memory and from the run database) and a board's buffer."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest
from dashboard_helpers import sample
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.dashboard.buffers import BoardBuffer
from bench.dashboard.decimate import bucket_sql, bucket_ticks_for, buckets, minmax_series, sql_rows_to_buckets
from bench.dashboard.hub import DashboardHub
from bench.recording import RecordStream, RunRecorder
from bench.records import Gap
from bench.store import RunStore, SampleWriter, run_metadata


def rows_of(ticks: list[int]) -> np.ndarray:
    rows = []
    for tick in ticks:
        s = sample(tick)
        rows.append((s.tick, 0.0, s.position_mm, s.force_n, s.pwm, s.setpoint, s.mode, s.status, s.faults))
    return np.asarray(rows, dtype=np.float64).reshape(-1, 9)


@settings(max_examples=60, deadline=None)
@given(
    ticks=st.lists(st.integers(0, 500), min_size=1, max_size=300, unique=True).map(sorted),
    bt=st.integers(1, 25),
)
def test_buckets_hold_the_count_min_max_and_last_setpoint_of_their_ticks(ticks: list[int], bt: int) -> None:
    rows = rows_of(ticks)
    out = buckets(rows, bt, 0, 600 // bt + 1)
    expected: dict[int, list[int]] = {}
    for tick in ticks:
        expected.setdefault(tick // bt, []).append(tick)
    assert [b[0] for b in out] == sorted(expected)  # empty buckets left out: drawn as gaps
    for row in out:
        members = [sample(t) for t in expected[row[0]]]
        assert row[1] == len(members)
        assert row[2] == pytest.approx(min(m.position_mm for m in members))
        assert row[3] == pytest.approx(max(m.position_mm for m in members))
        assert row[4] == pytest.approx(min(m.force_n for m in members))
        assert row[5] == pytest.approx(max(m.force_n for m in members))
        assert (row[6], row[7]) == (min(m.pwm for m in members), max(m.pwm for m in members))
        assert row[9] == members[-1].mode


def test_a_range_of_buckets_is_cut_on_absolute_ticks() -> None:
    rows = rows_of(list(range(100)))
    out = buckets(rows, 10, 3, 6)
    assert [(b[0], b[1]) for b in out] == [(3, 10), (4, 10), (5, 10)]
    assert buckets(rows, 10, 6, 6) == []
    assert bucket_ticks_for(3000, 300) == 10 and bucket_ticks_for(100, 400) == 1
    with pytest.raises(ValueError):
        bucket_ticks_for(0, 100)


def test_the_run_database_gives_the_same_buckets_as_memory(tmp_path) -> None:
    path = tmp_path / "run.db"
    store = RunStore.create(path)
    run_id = store.start_run("t", run_metadata(port="x", boards={}), tick_s=0.01)
    writer = SampleWriter(path, run_id, tick_s=0.01)
    ticks = [t for t in range(0, 400) if t % 37 not in (5, 6)]  # with holes
    recorder = RunRecorder(writer, RecordStream())
    for tick in ticks:
        recorder.offer(sample(tick))
    writer.close()
    conn = sqlite3.connect(path)
    for bt in (1, 7, 10):
        sql = conn.execute(bucket_sql(bt), {"run": run_id, "board": 0x10, "t0": 50, "t1": 333}).fetchall()
        memory = buckets(rows_of(ticks), bt, -(-50 // bt), 333 // bt)
        from_db = [b for b in sql_rows_to_buckets(sql) if b[0] * bt >= 50 and (b[0] + 1) * bt <= 333]
        assert from_db == memory
    conn.close()
    store.close()


def test_minmax_series_keeps_peaks_and_caps_the_points() -> None:
    x = np.arange(10_000) * 0.01
    y = np.zeros_like(x)
    y[4321] = 50.0
    y[8000] = -7.0
    with_nan = y.copy()
    with_nan[100:200] = np.nan
    out_x, (out_y, out_n) = minmax_series(x, [y, with_nan], 400)
    assert len(out_x) <= 400 and np.all(np.diff(out_x) >= 0)
    assert out_y.max() == 50.0 and out_y.min() == -7.0
    assert np.nanmax(out_n) == 50.0
    small_x, _ = minmax_series(x[:10], [y[:10]], 400)
    assert len(small_x) == 10


def test_buffer_keeps_its_capacity_in_tick_order_and_counts_every_sample() -> None:
    buffer = BoardBuffer(capacity=50)
    for tick in range(0, 400, 2):
        buffer.append(tuple(rows_of([tick])[0]))
    assert buffer.health.samples == 200
    assert len(buffer.live) == 50
    assert buffer.first_tick == 300 and buffer.last_tick == 398
    assert buffer.period_ticks == 2
    assert buffer.total == 200 and buffer.first_index == 150
    assert buffer.index_after_tick(350) == 176
    assert list(buffer.rows_from(198)[:, 0]) == [396, 398]
    assert buffer.segment_first_tick == 0  # kept when the start scrolled out


def test_a_tick_that_goes_back_starts_a_new_segment() -> None:
    hub = DashboardHub(buffer_s=5.0)
    for tick in (10, 11, 12, 5, 6):
        hub.add_sample("0x10", sample(tick), 0.0)
    with hub.locked() as boards:
        buffer = boards["0x10"]
        assert buffer.segment == 1 and buffer.first_tick == 5 and buffer.health.segments == 1
        assert buffer.health.samples == 5


def test_the_hub_records_the_gap_a_sample_carries_and_lone_gaps() -> None:
    hub = DashboardHub()
    hub.add_sample("0x10", sample(1), 0.0)
    hub.add_sample("0x10", sample(5, gap=Gap(0x10, 2, 4, 2, 1)), 0.0)
    hub.on_record(Gap(0x10, 6, 9, 4, 0))
    with hub.locked() as boards:
        buffer = boards["0x10"]
        assert [(g.first_tick, g.last_tick, g.lost, g.kind) for g in buffer.gaps] == [
            (2, 4, 2, "link"),
            (2, 4, 1, "dropped"),
            (6, 9, 4, "link"),
        ]
        assert (buffer.health.link_lost, buffer.health.dropped, buffer.health.gaps) == (6, 1, 3)


def test_the_hub_is_a_record_stream_view_that_a_failing_page_cannot_stop() -> None:
    stream = RecordStream()
    hub = DashboardHub()
    stream.subscribe(hub.on_record, "dashboard")
    stream.subscribe(lambda record: 1 / 0, "broken view")
    for tick in range(3):
        stream.publish(sample(tick))
    assert hub.board_keys() == ["0x10"]
    with hub.locked() as boards:
        assert boards["0x10"].health.samples == 3
    assert stream.errors == {"dashboard": 0, "broken view": 3}
