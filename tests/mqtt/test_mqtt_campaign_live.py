"""``campaign run --mqtt``: the campaign runner publishes its events and every recorded sample through
``attach_mqtt``; a plain subscriber sees the same samples, in the same order, as the run's database."""

from __future__ import annotations

import json
from pathlib import Path

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import run_campaign
from bench.mqtt import attach_mqtt
from bench.mqtt.payloads import decode_telemetry
from bench.recording import RecordStream
from bench.records import SAMPLE_FIELDS
from bench.store import RunStore

FIELDS = tuple(f.name for f in SAMPLE_FIELDS)

CAMPAIGN = """
[campaign]
name = "mqttshort"
seed = 2
[columns.simulation]
plant = "linear"
registers = { FORCE_LIMIT = 0 }  # the linear model is not bounded in force: no force fault
[columns.experiment]
plant = "nonlinear"
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
columns = ["simulation"]
start_mm = 100.0
target_mm = 150.0
pre_s = 0.5
duration_s = 2.5
settle_s = 1.0
"""


async def test_campaign_publishes_events_and_the_recorded_samples(
    mqtt_broker, collector, tmp_path: Path
) -> None:
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    spec = load_campaign(path)
    results = ResultsDir.create(tmp_path / "out", spec, None)
    sub = await collector("pneumo/v1/lab-c/#")
    sink = await attach_mqtt(mqtt_broker.url, bench_id="lab-c")
    stream = RecordStream()
    stream.subscribe(sink.on_record, "mqtt")
    try:
        result = await run_campaign(spec, results, stream=stream)
    finally:
        stats = await sink.close()
    assert result.runs_done == 1 and not result.failures
    await sub.wait_for(lambda: any(b"campaign_finished" in p for p in sub.on("/events")), what="campaign end")
    events = [json.loads(p) for p in sub.on("/events")]
    assert [e["event"] for e in events] == [
        "campaign_started",
        "experiment_started",
        "experiment_finished",
        "campaign_finished",
    ]
    assert events[2]["experiment"] == "pstep" and events[2]["detail"]["status"] == "completed"
    (run,) = spec.runs()
    with RunStore.open(results.db_path(run)) as store:
        (info,) = store.runs()
        logged = [tuple(getattr(s, k) for k in FIELDS) for s in store.samples(info.run_id)]
        stored_events = store.events(info.run_id)
    published = [
        tuple(getattr(r, k) for k in FIELDS)
        for p in sub.on("/telemetry")
        for r in decode_telemetry(p).samples
    ]
    assert len(logged) >= 100 and published == logged  # every field the view has, the store has
    assert [e.event for e in stored_events] == ["experiment_started", "experiment_finished"]
    assert [(e.event, e.run, e.detail) for e in stored_events] == [
        (e["event"], e["run"], e["detail"]) for e in events[1:3]
    ]
    assert stats.dropped_batches == 0 and stats.unsent_at_close == 0
