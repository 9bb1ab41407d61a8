"""Pure bookkeeping: reply timeouts from baud and frame size, loss counting from sequence numbers and
ticks (property-tested), the consumer queue's drop accounting."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.client.loss import BoardTickTracker, FrameSequenceTracker
from bench.client.stream import TelemetryStream
from bench.client.timing import attempt_timeouts, reply_timeout_s, wire_time_s
from bench.records import TelemetrySample


def test_reply_timeout_is_wire_time_of_both_frames_plus_margin() -> None:
    assert wire_time_s(64, 115_200) == pytest.approx(640 / 115_200)
    assert reply_timeout_s(115_200, 20, 64, margin_s=0.1) == pytest.approx(84 * 10 / 115_200 + 0.1)
    assert reply_timeout_s(9_600, 20, 64, margin_s=0.0) == pytest.approx(
        12 * reply_timeout_s(115_200, 20, 64, 0.0)
    )
    assert attempt_timeouts(0.1, 3, 2.0) == pytest.approx((0.1, 0.2, 0.4))
    with pytest.raises(ValueError, match="attempts"):
        attempt_timeouts(0.1, 0)


@settings(max_examples=60, deadline=None)
@given(
    start=st.integers(0, 2**32 - 1),
    period=st.integers(1, 5),
    kept=st.lists(st.booleans(), min_size=2, max_size=300),
)
def test_tick_and_sequence_loss_equals_what_was_removed(start: int, period: int, kept: list[bool]) -> None:
    kept[0] = kept[-1] = True  # losses are counted between the first and last sample seen
    ticks = BoardTickTracker(period)
    frames = FrameSequenceTracker()
    lost_ticks = lost_frames = 0
    for k, keep in enumerate(kept):
        if keep:
            lost_ticks += ticks.observe(0x10, (start + k * period) % 2**32)  # the tick wraps at 2^32
            lost_frames += frames.observe(k % 256)
    removed = kept.count(False)
    assert lost_ticks == removed == ticks.lost.get(0x10, 0)
    if removed < 256:  # a u8 sequence cannot see a run of 256 lost frames: the ticks can
        assert lost_frames == removed == frames.frames_lost


def test_tick_going_back_is_a_restart_not_a_loss() -> None:
    tracker = BoardTickTracker(1)
    assert [tracker.observe(0x10, t) for t in (500, 501, 3, 4)] == [0, 0, 0, 0]
    assert tracker.restarts == 1 and tracker.lost == {}


def _sample(tick: int) -> TelemetrySample:
    return TelemetrySample(0x10, tick, 0.0, 0.0, 0, 0.0, 0, 0, 0, tick % 256)


async def test_full_queue_drops_new_samples_and_reports_one_gap() -> None:
    stream = TelemetryStream(0x10, capacity=3)
    for tick in range(10):
        if tick != 6:  # tick 6 is lost on the link: tick 7 arrives saying one is missing before it
            stream.offer(_sample(tick), link_lost_before=1 if tick == 7 else 0, period_ticks=1)
    got = [await stream.get(1.0) for _ in range(3)]
    assert [s.tick for s in got] == [0, 1, 2]
    assert stream.dropped == 6 and stream.link_lost == 1
    stream.offer(_sample(10), link_lost_before=0, period_ticks=1)
    late = await stream.get(1.0)
    assert late.gap is not None
    assert (late.gap.first_tick, late.gap.last_tick, late.gap.dropped, late.gap.link_lost) == (3, 9, 6, 1)
    assert late.gap.lost_samples == 7 == late.gap.last_tick - late.gap.first_tick + 1


async def test_stream_end_delivers_what_is_queued_then_raises_the_error() -> None:
    stream = TelemetryStream(0x10)
    stream.offer(_sample(1), 0, 1)
    stream.end(ConnectionError("gone"))
    assert (await stream.get(1.0)).tick == 1
    with pytest.raises(ConnectionError, match="gone"):
        await stream.get(1.0)
