"""``campaign run --dashboard``: the campaign process serves the page; the hub is one more view of the
campaign's record stream and holds every sample its run database holds."""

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


async def test_a_campaign_serves_its_own_dashboard_while_it_runs(tmp_path: Path, capsys) -> None:
    path = tmp_path / "c.toml"
    path.write_text(CAMPAIGN)
    spec = load_campaign(path)
    results = ResultsDir.create(tmp_path / "out", spec, None)
    stream = RecordStream()
    dashboard = await CampaignDashboard.start("127.0.0.1:0", stream, spec.name, results.root)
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
        result = await run_campaign(spec, results, stream=stream)
        await asyncio.wait_for(watcher, 10.0)
        async with httpx2.AsyncClient() as http:
            page = await http.get(url, follow_redirects=True)
            runs = await http.get(f"{base}/api/runs")  # the cookie: the results folder is open there
    finally:
        watcher.cancel()
        await dashboard.close()
    assert result.runs_done == 1 and not result.failures
    assert page.status_code == 200 and "dashboard.js" in page.text
    assert [r["label"] for r in runs.json()["runs"]] == ["simulation/pstep/r1"]
    events = [e["event"] for f in frames for e in f.get("events", [])]
    assert events[-3:] == ["experiment_started", "experiment_finished", "campaign_finished"]
    assert frames[0]["type"] == "welcome" and frames[0]["commands"] == {"enabled": []}
    (run,) = spec.runs()
    with RunStore.open(results.db_path(run)) as store:
        (info,) = store.runs()
        logged = [s.tick for s in store.samples(info.run_id)]
    with dashboard.hub.locked() as boards:
        held = [int(t) for t in boards["0x10"].live[:, 0]]
    assert len(logged) >= 100 and held == logged  # the view holds exactly what the store holds
    board_frames = [f["boards"]["0x10"] for f in frames if f["type"] == "frame" and "0x10" in f["boards"]]
    raw = {int(row[0]) for b in board_frames for row in b.get("raw", [])}
    bt = frames[0]["bucket_ticks"]
    buckets = {row[0]: row[1] for b in board_frames for row in b.get("buckets", [])}
    # samples recorded before the page connected came as buckets, the later ones raw as well
    before = [t for t in logged if t not in raw]
    assert before and all(t // bt in buckets for t in before)
    for k, n in buckets.items():
        assert n == sum(1 for t in logged if t // bt == k)
    assert raw <= set(logged) and max(raw) == logged[-1]
