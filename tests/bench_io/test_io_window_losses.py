"""A run's samples plus its counted gaps cover exactly its window, whichever sample is lost: the one just
before the window, every position inside it, the last one with or without a sample after the window,
through the real store."""

from __future__ import annotations

from pathlib import Path

import pytest

from bench.client.loss import BoardTickTracker
from bench.recording import RunRecorder
from bench.records import Gap, TelemetrySample
from bench.store import RunStore, SampleWriter, run_metadata

START, END = 100, 120
"""The window: ticks 100..119."""


def _stream(lost: set[int], last_tick: int) -> list[TelemetrySample]:
    """Samples of ticks 95..last_tick without ``lost``, each carrying the gap before it as the client's
    tick tracker finds it."""
    tracker = BoardTickTracker(1)
    out = []
    for tick in range(START - 5, last_tick + 1):
        if tick in lost:
            continue
        missed = tracker.observe(0x10, tick)
        gap = Gap(0x10, tick - missed, tick - 1, missed, 0) if missed else None
        out.append(TelemetrySample(0x10, tick, 1.0, 2.0, 3, 4.0, 2, 1, 0, tick % 256, gap))
    return out


@pytest.mark.parametrize("after", [True, False], ids=["samples-after-the-window", "window-last"])
@pytest.mark.parametrize("lost", [START - 1, *range(START, END)])
def test_samples_and_gaps_fill_the_window_whatever_sample_is_lost(
    tmp_path: Path, lost: int, after: bool
) -> None:
    db = tmp_path / "run.db"
    with RunStore.create(db) as store:
        run_id = store.start_run("w", run_metadata(port="", boards={}), tick_s=0.01, start_tick=START)
    writer = SampleWriter(db, run_id, tick_s=0.01, start_tick=START)
    recorder = RunRecorder(writer, None, START, END)
    done = False
    for sample in _stream({lost}, END + 3 if after else END - 1):
        done = recorder.offer(sample) or done
    if not done:  # the window's last sample never came: the executor records the tail after its timeout
        recorder.tail_gap(0x10)
    writer.close()
    with RunStore.open(db) as store:
        samples = [s.tick for s in store.iter_samples(run_id)]
        gaps = store.gaps(run_id)
    counted = sum(g.lost_samples for g in gaps)
    assert len(samples) + counted == END - START
    assert recorder.counts.samples + recorder.counts.lost_samples == END - START
    assert counted == (1 if START <= lost < END else 0)
    assert all(START <= t < END for t in samples)
