"""Min/max decimation (in memory and from the run database) and a board's buffer."""

from __future__ import annotations

import sqlite3

import numpy as np
import pytest
from dashboard_helpers import feed, sample
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.dashboard.buffers import BoardBuffer
from bench.dashboard.decimate import bucket_sql, bucket_ticks_for, buckets, minmax_series, sql_rows_to_buckets
from bench.dashboard.hub import DashboardHub
from bench.recording import RecordStream, RunRecorder
from bench.records import Gap
from bench.store import RunStore, SampleWriter, run_metadata


def gaps_of(buffer: BoardBuffer) -> list[tuple[int, int, int, str]]:
    return [(g.first_tick, g.last_tick, g.lost_samples, g.kind) for g in buffer.gaps]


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
        for off in (0, 1234):  # a later timeline segment: ticks placed after a device restart
            t0, t1 = 50 + off, 333 + off
            params = {"run": run_id, "board": 0x10, "t0": t0, "t1": t1, "off": off}
            sql = conn.execute(bucket_sql(bt), params).fetchall()
            shifted = rows_of(ticks)
            shifted[:, 0] += off
            memory = buckets(shifted, bt, -(-t0 // bt), t1 // bt)
            from_db = [b for b in sql_rows_to_buckets(sql) if b[0] * bt >= t0 and (b[0] + 1) * bt <= t1]
            assert from_db == memory and memory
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
    assert buffer.first_recorded_tick == 0  # kept when the start scrolled out


def test_a_restarted_device_continues_the_timeline_after_its_silence_as_a_counted_outage() -> None:
    hub = DashboardHub(buffer_s=5.0)
    for tick, rx in ((10, 100.0), (11, 100.01), (12, 100.02), (5, 102.02), (6, 102.03)):
        hub.add_sample("0x10", sample(tick), rx)
    with hub.locked() as boards:
        buffer = boards["0x10"]
        ticks = [int(t) for t in buffer.live[:, 0]]
        # 2 s silent: the device's tick 5 is placed 200 ticks after its tick 12; nothing drawn is dropped
        assert ticks == [10, 11, 12, 212, 213]
        assert [s.wire() for s in buffer.segments] == [[10, 0], [212, 207]]
        assert gaps_of(buffer) == [(13, 211, 199, "outage")]
        assert buffer.health.restarts == 1 and buffer.health.outages == 1 and buffer.health.outage_lost == 199
        assert buffer.health.samples == 5


def test_a_link_that_came_back_is_an_outage_of_exactly_the_ticks_it_missed() -> None:
    hub = DashboardHub()
    feed(hub, range(100))
    hub.link_down("DeviceDisconnected: unplugged")
    assert hub.link["state"] == "down" and hub.link["error"] == "DeviceDisconnected: unplugged"
    hub.link_up(session=2)
    feed(hub, range(350, 360))  # the device kept counting while the link was away
    with hub.locked() as boards:
        buffer = boards["0x10"]
        assert gaps_of(buffer) == [(100, 349, 250, "outage")]
        assert [s.wire() for s in buffer.segments] == [[0, 0], [350, 0]]  # same offset, the next recording
        assert buffer.segments[-1].session == 2 and buffer.health.restarts == 0
    assert hub.link["state"] == "up" and hub.link["outages"] == 1


def test_the_hub_records_the_gap_a_sample_carries_and_lone_gaps() -> None:
    hub = DashboardHub()
    hub.add_sample("0x10", sample(1), 0.0)
    hub.add_sample("0x10", sample(5, gap=Gap(0x10, 2, 4, 2, 1)), 0.0)
    hub.on_record(Gap(0x10, 6, 9, 4, 0))
    with hub.locked() as boards:
        buffer = boards["0x10"]
        assert [(g.first_tick, g.last_tick, g.lost_samples, g.kind) for g in buffer.gaps] == [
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
