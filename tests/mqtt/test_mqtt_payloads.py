"""JSON payloads: telemetry batches round-trip; the batcher cuts batches by count and by age."""

from __future__ import annotations

import json

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from bench.mqtt.batcher import Batcher
from bench.mqtt.payloads import (
    PayloadError,
    TelemetryBatch,
    decode_telemetry,
    encode_event,
    encode_reply,
    encode_state,
    encode_telemetry,
    loads_object,
)
from bench.records import TelemetrySample, run_event

rows = st.builds(
    TelemetrySample,
    board=st.just(0x10),
    seq=st.integers(0, 255),
    tick=st.integers(0, 2**32 - 1),
    position_mm=st.floats(-10, 210, allow_nan=False),
    force_n=st.floats(-150, 150, allow_nan=False),
    pwm=st.integers(-255, 255),
    setpoint=st.floats(-200, 200, allow_nan=False),
    mode=st.integers(0, 5),
    status=st.integers(0, 0xFF),
    faults=st.integers(0, 0xFF),
)


@given(st.lists(rows, min_size=1, max_size=20), st.integers(0, 10**6), st.integers(0, 10**4))
@settings(max_examples=100, deadline=None)
def test_telemetry_batch_round_trips(samples: list[TelemetrySample], batch_seq: int, lost: int) -> None:
    batch = TelemetryBatch("lab-a", 0x10, batch_seq, lost, tuple(samples))
    payload = encode_telemetry(batch)
    assert decode_telemetry(payload) == batch
    body = json.loads(payload)
    assert body["schema"] == "pneumo/v1" and body["board"] == "0x10"
    assert (body["first_tick"], body["last_tick"], body["count"]) == (
        samples[0].tick,
        samples[-1].tick,
        len(samples),
    )


def test_decoder_names_the_bad_key() -> None:
    sample = TelemetrySample(0x10, 2, 3.0, 4.0, 5, 6.0, 2, 0, 0, 1)
    good = json.loads(encode_telemetry(TelemetryBatch("b", 0x10, 0, 0, (sample,))))
    for mutate, fragment in [
        (lambda b: b.update(schema="pneumo/v0"), "schema"),
        (lambda b: b.pop("batch_seq"), "batch_seq"),
        (lambda b: b.update(count=3), "count"),
        (lambda b: b["samples"][0].update(pwm=1.5), r"samples\[0\].pwm"),
        (lambda b: b["samples"][0].pop("tick"), r"samples\[0\]"),
        (lambda b: b.update(board="16"), "board address"),
    ]:
        body = json.loads(json.dumps(good))
        mutate(body)
        with pytest.raises(ValueError, match=fragment):
            decode_telemetry(json.dumps(body))
    with pytest.raises(PayloadError, match="not UTF-8 JSON"):
        loads_object(b"\xff")
    with pytest.raises(PayloadError, match="NaN"):
        loads_object('{"a": NaN}')
    with pytest.raises(PayloadError, match="expected an object"):
        loads_object("[1]")


def test_event_reply_state_layouts() -> None:
    event = run_event("experiment_failed", time_s=12.5, experiment="step", boards=[0x10], error="boom")
    ev = json.loads(encode_event("b", event))
    assert ev["event"] == "experiment_failed" and ev["boards"] == ["0x10"] and ev["error"] == "boom"
    assert ev["time"] == 12.5 and ev["detail"] == {} and ev["run"] is None
    with pytest.raises(ValueError, match="needs the error"):
        run_event("campaign_failed")
    with pytest.raises(ValueError, match="not one of"):
        run_event("campaign_exploded")
    ok = json.loads(encode_reply("b", 0x10, "ks", "42", applied={"KS": 1.0}))
    assert ok["ok"] is True and ok["id"] == "42" and ok["applied"] == {"KS": 1.0}
    err = json.loads(encode_reply("b", 0x10, "ks", None, error={"code": "OUT_OF_RANGE"}))
    assert err["ok"] is False and err["error"]["code"] == "OUT_OF_RANGE"
    with pytest.raises(ValueError, match="either"):
        encode_reply("b", 0x10, "ks", None)
    with pytest.raises(ValueError, match="clash"):
        encode_state("b", 0x10, {"board": "x"})
    with pytest.raises(ValueError):
        encode_state("b", 0x10, {"x": float("nan")})


def row(tick: int) -> TelemetrySample:
    return TelemetrySample(0x10, tick, 1.0, 2.0, 3, 4.0, 2, 0, 0, tick % 256)


def test_batcher_cuts_by_count_and_numbers_batches_per_board() -> None:
    b = Batcher("lab", batch_samples=3, max_age_s=1.0)
    out = [b.add(0x10, row(t), now_s=0.0) for t in range(7)]
    batches = [x for x in out if x is not None]
    assert [x.batch_seq for x in batches] == [0, 1]
    assert [r.tick for x in batches for r in x.samples] == list(range(6))
    assert b.add(0x11, row(0), now_s=0.0) is None  # other board, own numbering
    assert b.pending_samples() == 2
    rest = b.flush_all()
    assert sorted((x.board, x.batch_seq, len(x.samples)) for x in rest) == [(0x10, 2, 1), (0x11, 0, 1)]
    assert b.flush_all() == []


def test_batcher_flushes_stale_batches_and_carries_link_losses() -> None:
    b = Batcher("lab", batch_samples=10, max_age_s=0.2)
    b.note_lost(0x10, 4)
    b.add(0x10, row(0), now_s=1.0, lost_before=2)
    b.add(0x10, row(1), now_s=1.15)
    assert b.flush_stale(now_s=1.19) == []
    (batch,) = b.flush_stale(now_s=1.25)
    assert batch.lost_samples == 6 and len(batch.samples) == 2
    b.add(0x10, row(2), now_s=5.0)
    (batch,) = b.flush_all()
    assert batch.lost_samples == 0 and batch.batch_seq == 1


def test_batcher_parameters_checked() -> None:
    with pytest.raises(ValueError, match="samples per batch"):
        Batcher("x", 0, 1.0)
    with pytest.raises(ValueError, match="max age"):
        Batcher("x", 1, 0.0)
