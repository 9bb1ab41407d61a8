"""``campaign run --dashboard``: the campaign process serves the page; the hub is one more view of the
campaign's record stream and holds every sample its run database holds, the valve calibration's included;
the campaign panel follows the plan to the scorecard."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import httpx2
from websockets.asyncio.client import connect

from bench.campaign.layout import ResultsDir
from bench.campaign.loader import load_campaign
from bench.campaign.runner import run_campaign
from bench.dashboard.server import CampaignDashboard
from bench.recording import RecordStream
from bench.store import RunStore

CAMPAIGN = """
[campaign]
name = "dashshort"
seed = 2
[columns.simulation]
plant = "linear"
registers = { FORCE_LIMIT = 0 }
[columns.experiment]
plant = "nonlinear"
calibrate_valves = true
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
columns = ["simulation", "experiment"]
start_mm = 100.0
target_mm = 150.0
pre_s = 0.5
duration_s = 2.5
settle_s = 1.0
"""


async def test_a_campaign_serves_its_own_dashboard_while_it_runs(tmp_path: Path, capsys) -> None:
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    spec = load_campaign(path)
    results = ResultsDir.create(tmp_path / "out", spec, None)
    stream = RecordStream()
    dashboard = await CampaignDashboard.start(
        "127.0.0.1:0", stream, spec, results, token_file=tmp_path / "token"
    )
    url = dashboard.running.url
    assert capsys.readouterr().err.strip() == f"dashboard: {url}"
    base, query = url.split("/?")
    frames: list[dict[str, Any]] = []

    async def watch() -> None:
        ws_url = base.replace("http://", "ws://") + f"/ws?{query}"
        async with connect(ws_url, origin=base) as ws:  # type: ignore[arg-type]
            await ws.send(json.dumps({"type": "hello", "tab": "campaign-test", "view": {}}))
            async for text in ws:
                frames.append(json.loads(text))
                if any(e["event"] == "campaign_finished" for e in frames[-1].get("events", [])):
                    return

    watcher = asyncio.create_task(watch())
    try:
        result = await run_campaign(spec, results, stream=stream, progress=dashboard.progress(spec))
        await asyncio.wait_for(watcher, 10.0)
        await dashboard.finish(result)
        async with httpx2.AsyncClient() as http:
            page = await http.get(url, follow_redirects=True)
            runs = await http.get(f"{base}/api/runs")  # the cookie: the results folder is open there
            report = await http.get(f"{base}/report/report.html")
            outside = await http.get(f"{base}/report/../c.toml")
        panel, _ = dashboard.panel.snapshot()
    finally:
        watcher.cancel()
        await dashboard.close()
    assert result.runs_done == 2 and not result.failures
    assert page.status_code == 200 and "main.js" in page.text
    labels = [r["label"] for r in runs.json()["runs"]]
    assert labels == ["experiment/pstep/r1", "simulation/pstep/r1", "experiment/valve_calibration"]
    assert report.status_code == 200 and "Campaign dashshort" in report.text and outside.status_code == 404
    events = [e["event"] for f in frames for e in f.get("events", [])]
    assert events[-3:] == ["experiment_started", "experiment_finished", "campaign_finished"]
    assert frames[0]["type"] == "welcome" and frames[0]["commands"] == {"enabled": []}
    # the panel: both runs done with the report's line for each, the scorecard of summary.json
    assert panel["state"] == "finished" and panel["counts"] == {"completed": 2}
    assert [r["key"] for r in panel["runs"]] == ["simulation/pstep/r1", "experiment/pstep/r1"]
    assert all(r["verdict"] in ("ok", "FAIL") and "rise" in r["summary"] for r in panel["runs"])
    assert all(r["figures"]["rise_s"] > 0 for r in panel["runs"])
    summary = json.loads(results.root.joinpath("summary.json").read_text())
    assert panel["result"]["scorecard"]["counts"] == summary["scorecard"]
    assert panel["result"]["files"]["html"] == "/report/report.html"
    assert any("calibrating the valves" in e["text"] for e in panel["log"])
    # the valve calibration's samples reached the page (stored first, in their own database)
    (calibration_db,) = results.root.glob("calibration-experiment.*.db")
    with RunStore.open(calibration_db) as store:
        (info,) = store.runs()
        assert info.status == "completed" and info.experiment == "valve_calibration"
        calibrated = [s.tick for s in store.samples(info.run_id)]
    assert len(calibrated) > 500
    run = next(r for r in spec.runs() if r.column == "experiment")
    with RunStore.open(results.db_path(run)) as store:
        (info,) = store.runs()
        logged = [s.tick for s in store.samples(info.run_id)]
    with dashboard.hub.locked() as boards:
        buffer = boards["0x10"]
        held = [int(t) - buffer.timeline_offset for t in buffer.live[:, 0]]
    assert len(logged) >= 100 and held[-len(logged) :] == logged  # the view holds what the store holds
    board_frames = [f["boards"]["0x10"] for f in frames if f["type"] == "frame" and "0x10" in f["boards"]]
    offset = buffer.timeline_offset
    raw = {int(row[0]) - offset for b in board_frames for row in b.get("raw", [])}
    assert set(logged) <= raw and max(raw) == logged[-1]  # every sample of the run reached the page
    panels = [f["panel"] for f in frames if "panel" in f]
    assert any(p["current"] and p["current"]["key"] == "experiment/pstep/r1" for p in panels)
