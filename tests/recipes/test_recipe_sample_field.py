"""docs/architecture.md, "Add a sample field": one field in bench/records.py's SAMPLE_FIELDS of a copy of
the package, computed from the telemetry message on the wire (the force ADC count n_p the board sends, which
the bench so far only converted to force_n), with no other edit. A campaign on the emulator with MQTT (a
real mosquitto) and its own dashboard (the distribution's Chromium) then carries it into the run database,
the CSV export, the MQTT descriptor and telemetry, the dashboard's websocket and page, the runs viewer
(API and page), and a sweep's kept trace: each holds the wire's count, whose eq (40) force is the force_n
beside it."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest
from helpers.broker import Broker

from protocol.values import force_count_to_n

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "dashboard"))  # its Chromium, as bench_dashboard
from dashboard_browser import free_port, launched

ROOT = Path(__file__).resolve().parents[2]
FIELD = "force_count"

NEW_FIELD = """    RecordField(
        "force_count",
        INT,
        "count",
        "Force ADC count n_p as the board sent it (force_n is eq (40) of it).",
        source=lambda s, tick, seq: s.force_count,
    ),
"""

CAMPAIGN = """
[campaign]
name = "field"
seed = 4

[columns.experiment]
plant = "nonlinear"

[device]
WATCHDOG_MS = 500

[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 100.0
target_mm = 60.0
settle_s = 1.0
pre_s = 0.2
duration_s = 1.5
"""

SWEEP = """
[sweep]
name = "field-sweep"
campaign = "{campaign}"
experiments = ["pstep"]
sampler = "random"
samples = 1
seed = 2
traces = "all"

[[parameter]]
name = "plant.friction.viscous_n_s_m"
distribution = "uniform"
low = 60.0
high = 90.0
"""

SUBSCRIBER = textwrap.dedent(
    """
    import asyncio, json, sys
    import aiomqtt

    async def main(port, out):
        async with aiomqtt.Client("127.0.0.1", port) as client:
            await client.subscribe("pneumo/v1/#", qos=1)
            print("ready", flush=True)
            with open(out, "a") as fh:
                async for message in client.messages:
                    record = {"topic": str(message.topic), "payload": message.payload.decode()}
                    fh.write(json.dumps(record) + "\\n")
                    fh.flush()

    asyncio.run(main(int(sys.argv[1]), sys.argv[2]))
    """
)


def _copy_with_the_field(tmp_path: Path) -> Path:
    copy = tmp_path / "pkg"
    for package in ("protocol", "bench", "emulator"):
        shutil.copytree(ROOT / package, copy / package, ignore=shutil.ignore_patterns("__pycache__"))
    spec = copy / "bench" / "records.py"
    anchor = '    RecordField("pwm", INT, "PWM",'
    text = spec.read_text()
    assert text.count(anchor) == 1
    spec.write_text(text.replace(anchor, NEW_FIELD + anchor))  # the one edit
    return copy


def _assert_eq40(
    counts: list[Any], forces: list[Any], where: str, least: int = 50, distinct: int = 3
) -> None:
    """The field holds the wire's count: varying, and force_n is its eq (40) force in every sample."""
    assert len(counts) == len(forces) >= least, where
    assert len(set(counts)) >= distinct, f"{where}: {FIELD} is constant"
    bad = [
        (c, f) for c, f in zip(counts, forces, strict=True) if abs(force_count_to_n(int(c)) - float(f)) > 1e-3
    ]
    assert not bad, f"{where}: {FIELD} and force_n disagree: {bad[:3]}"


def _page_and_websocket(url: str, out: Path, done: Path) -> dict[str, Any]:
    """Open the campaign's page while it runs; read the tile's words, the websocket's welcome and frames,
    then (the campaign finished) the runs viewer's API and page."""
    messages: list[dict[str, Any]] = []
    base, query = url.split("/?")
    token = query.split("token=")[1]
    with launched() as chromium:
        context = chromium.new_context(viewport={"width": 1400, "height": 1000})
        page = context.new_page()
        page.on(
            "websocket",
            lambda ws: ws.on("framereceived", lambda payload: messages.append(json.loads(payload))),
        )
        page.goto(url)
        page.wait_for_function(
            f"window.dashboard && dashboard.tile('0x10')?.readout.includes('{FIELD} ')",
            timeout=60_000,
        )
        readout = page.evaluate("dashboard.tile('0x10').readout")
        deadline = time.monotonic() + 180
        while not done.exists() and time.monotonic() < deadline:
            page.wait_for_timeout(200)
        assert done.exists(), "the campaign did not finish"
        listing = page.request.get(f"{base}/api/runs", params={"token": token, "path": str(out)}).json()
        run = next(r for r in listing["runs"] if "pstep" in r["label"])
        answer = page.request.get(
            f"{base}/api/run", params={"token": token, "db": run["db"], "run": run["run_id"], "points": 20000}
        ).json()
        page.evaluate("dashboard.show('runs')")
        page.evaluate(f"dashboard.runs.open({json.dumps(str(out))})")
        rows = page.evaluate("dashboard.runs.rows()")
        index = next(i for i, r in enumerate(rows) if "pstep" in r["label"])
        page.evaluate(f"dashboard.runs.choose([{index}])")
        page.wait_for_function(f"document.getElementById('runs-fields').textContent.includes('{FIELD}')")
        viewer_fields = page.evaluate("document.getElementById('runs-fields').textContent")
        context.close()
    return {"readout": readout, "messages": messages, "run": answer, "viewer_fields": viewer_fields}


@pytest.mark.timeout(900)
def test_a_new_sample_field_reaches_every_view_after_one_edit_to_the_specification(tmp_path: Path) -> None:
    copy = _copy_with_the_field(tmp_path)
    campaign = tmp_path / "field.toml"
    campaign.write_text(CAMPAIGN)
    env = {**os.environ, "PYTHONPATH": str(copy)}
    broker = Broker(tmp_path)
    broker.start()
    subscriber = campaign_run = None
    try:
        mqtt_log = tmp_path / "mqtt.jsonl"
        subscriber = subprocess.Popen(
            [sys.executable, "-c", SUBSCRIBER, str(broker.port), str(mqtt_log)],
            stdout=subprocess.PIPE,
            text=True,
        )
        assert subscriber.stdout is not None and subscriber.stdout.readline().strip() == "ready"
        out = tmp_path / "out"
        argv = [
            sys.executable, "-m", "bench", "campaign", "run", str(campaign), "--out", str(out),
            "--mqtt", f"mqtt://127.0.0.1:{broker.port}", "--dashboard", f"127.0.0.1:{free_port()}",
            "--dashboard-linger", "600",
        ]  # fmt: skip
        campaign_run = subprocess.Popen(
            argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        assert campaign_run.stderr is not None
        url = ""
        while not url:
            line = campaign_run.stderr.readline()
            assert line, f"the campaign exited before serving its page: {campaign_run.wait()}"
            if line.startswith("dashboard: "):
                url = line.split("dashboard: ", 1)[1].strip()
        seen = _page_and_websocket(url, out, out / "summary.json")
    finally:
        if campaign_run is not None:
            campaign_run.send_signal(signal.SIGINT)
            try:
                campaign_run.wait(timeout=30)
            except subprocess.TimeoutExpired:
                campaign_run.kill()
                campaign_run.wait()
        if subscriber is not None:
            subscriber.terminate()
            subscriber.wait(timeout=10)
        broker.stop()

    # the run database: a column, holding the wire's counts
    db = next(p for p in (out / "runs").glob("*/*.db") if "pstep" in p.name)
    with sqlite3.connect(db) as conn:
        counts, forces = zip(
            *conn.execute(f"SELECT {FIELD}, force_n FROM samples ORDER BY tick"), strict=True
        )
        described = json.loads(
            conn.execute("SELECT value FROM store_meta WHERE key = 'descriptor'").fetchone()[0]
        )
    _assert_eq40(list(counts), list(forces), "SQL")
    assert FIELD in [f["name"] for f in described["sample"]]

    # the CSV export, by the copy's command
    export = subprocess.run(
        [sys.executable, "-m", "bench", "export", str(db), "--csv", "--out", str(tmp_path / "csv")],
        env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert export.returncode == 0, export.stderr
    lines = next((tmp_path / "csv").glob("*-run1.csv")).read_text().splitlines()
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    at, force_at = header.index(FIELD), header.index("force_n")
    _assert_eq40([r[at] for r in rows], [r[force_at] for r in rows], "CSV")
    assert [int(r[at]) for r in rows] == list(counts)

    # MQTT: the retained descriptor, before the first batch, and every telemetry sample
    published = [json.loads(line) for line in mqtt_log.read_text().splitlines()]
    topics = [m["topic"] for m in published]
    first_batch = next(i for i, topic in enumerate(topics) if topic.endswith("/0x10/telemetry"))
    assert topics.index("pneumo/v1/bench0/descriptor") < first_batch
    descriptor = json.loads(published[topics.index("pneumo/v1/bench0/descriptor")]["payload"])
    assert FIELD in [f["name"] for f in descriptor["descriptor"]["sample"]]
    samples = [
        s
        for m in published
        if m["topic"].endswith("/0x10/telemetry")
        for s in json.loads(m["payload"])["samples"]
    ]
    _assert_eq40([s[FIELD] for s in samples], [s["force_n"] for s in samples], "MQTT")

    # the dashboard: its welcome's descriptor and columns, the raw rows of its frames, the tile's words
    welcome = next(m for m in seen["messages"] if m["type"] == "welcome")
    assert FIELD in [f["name"] for f in welcome["descriptor"]["sample"]]
    raw_at, raw_force = welcome["raw_columns"].index(FIELD), welcome["raw_columns"].index("force_n")
    assert {f"{FIELD}_min", f"{FIELD}_max"} <= set(welcome["bucket_columns"])
    raw = [
        row
        for m in seen["messages"]
        if m["type"] == "frame"
        for row in m["boards"].get("0x10", {}).get("raw", [])
    ]
    _assert_eq40([r[raw_at] for r in raw], [r[raw_force] for r in raw], "websocket raw", least=5, distinct=1)
    buckets = [
        row
        for m in seen["messages"]
        if m["type"] in ("frame", "fill")
        for row in (m["boards"].get("0x10", {}).get("buckets", []) if m["type"] == "frame" else m["buckets"])
    ]
    columns = {name: i for i, name in enumerate(welcome["bucket_columns"])}
    # a bucket's largest count is its smallest force (eq 40 falls with the count), and the other way round
    _assert_eq40(
        [b[columns[f"{FIELD}_max"]] for b in buckets] + [b[columns[f"{FIELD}_min"]] for b in buckets],
        [b[columns["force_n_min"]] for b in buckets] + [b[columns["force_n_max"]] for b in buckets],
        "websocket buckets",
        least=10,
        distinct=2,
    )
    assert f"{FIELD} " in seen["readout"] and "count" in seen["readout"]

    # the runs viewer: the API offers the field with its unit and its values; the page lists it
    run = seen["run"]
    assert {"name": FIELD, "unit": "count"}.items() <= next(
        f for f in run["fields"] if f["name"] == FIELD
    ).items()
    assert run["decimated"] is False
    _assert_eq40(run["signals"][FIELD], run["signals"]["force_n"], "runs viewer")
    assert FIELD in seen["viewer_fields"]

    # a sweep's kept trace
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP.format(campaign=campaign))
    done = subprocess.run(
        [sys.executable, "-m", "bench", "sweep", "run", str(sweep), "--workers", "1",
         "--out", str(tmp_path / "sw")],
        env=env, cwd=tmp_path, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stdout + done.stderr
    import pyarrow.dataset as ds

    traces = ds.dataset(tmp_path / "sw" / "traces", format="parquet").to_table()
    assert traces.schema.field(FIELD).type == "int64"
    _assert_eq40(traces.column(FIELD).to_pylist(), traces.column("force_n").to_pylist(), "sweep trace")
