"""The dashboard in a real headless Chromium (Debian's, through Playwright), as a user runs it.

Four emulated boards at 100 Hz on a stable --link (three in square-wave excitation, one in compliance),
watched by ``pneumo-bench dashboard --port LINK``: every tile draws new samples and changes on screen; the
compliance tile draws r_F on the force axis and shows x_d, ks and kI; a paused tile's cursor reads the
samples the session's run database holds; a dropped websocket resumes with no gap; the emulator killed and
started again - the tile resumes with its history, the outage drawn as a band and counted; the dashboard
itself restarted with the token it keeps in its file - the open tab comes back, the samples it never
recorded drawn and counted; a clicked command read back, a closed tab's board idle when its lease lapses;
a foreign origin and a missing token refused. The runs viewer overlays runs of two boards aligned at their
step and exports the CSV rows ``pneumo-bench export`` writes for that window, and a PNG with its legend.
``campaign run --dashboard``: the campaign panel through a short campaign to its scorecard.
"""

from __future__ import annotations

import asyncio
import base64
import csv
import io
import json
import os
import re
import signal
import sqlite3
import stat
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from dashboard_browser import REPO, DashboardProcess, EmulatorProcess, foreign_site, free_port
from dashboard_helpers import emulator
from PIL import Image, ImageChops

from bench.client import BoardClient
from protocol.constants import TICK_PERIOD_S, Mode

BOARDS = 4
RATE_HZ = 100
COMPLIANCE = "0x13"
KS_N_PER_MM, KI, TARGET_MM = 1.5, 0.25, 120.0


def set_in_motion(pty: str, boards: list[int]) -> None:
    """Square-wave excitation on every board but the last, each its own period, its rod clamped (open loop
    drifts to an end stop; clamped, the force follows the valves), the last in compliance (x_d TARGET_MM, ks
    and kI as above), all with the host watchdog off: the boards keep moving whatever host is attached (the
    dashboard here only watches them)."""

    async def configure() -> None:
        async with await BoardClient.connect(pty) as client:
            for i, board in enumerate(boards):
                await client.write(board, {"MODE": int(Mode.IDLE)})
                await client.write(board, {"CLEAR_FAULTS": 255})
                await client.write(board, {"WATCHDOG_MS": 0})
                if board == boards[-1]:
                    await client.write(board, {"KS": KS_N_PER_MM, "KI": KI, "POSITION_SETPOINT": TARGET_MM})
                    await client.write(board, {"MODE": int(Mode.COMPLIANCE)})
                    continue
                await client.set_clamped(board, True)
                await client.write(board, {"EXC_KIND": 1, "SQUARE_PERIOD": 40 + 6 * i, "SQUARE_AMPLITUDE": 45,
                                           "SQUARE_OFFSET": 0})  # fmt: skip
                await client.write(board, {"MODE": int(Mode.EXCITATION)})

    # Playwright's sync API holds this thread's event loop: the client runs in a thread of its own.
    errors: list[BaseException] = []
    thread = threading.Thread(target=lambda: _run(configure(), errors))
    thread.start()
    thread.join()
    if errors:
        raise errors[0]


def _run(coroutine: Any, errors: list[BaseException]) -> None:
    try:
        asyncio.run(coroutine)
    except BaseException as exc:
        errors.append(exc)


@dataclass
class Bench:
    emulator: EmulatorProcess
    dashboard: DashboardProcess
    folder: Path
    db: Path


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Bench]:
    folder = tmp_path_factory.mktemp("live")
    emu = EmulatorProcess(folder / "pneumo0", BOARDS).start()
    db = folder / "session.db"
    try:
        set_in_motion(emu.info["pty"], emu.addresses)
        args = ["--port", str(emu.link), "--runs", str(folder), "--db", str(db)]
        server = DashboardProcess(args, None, free_port(), token_file=folder / "dashboard.token").start()
        try:
            yield Bench(emu, server, folder, db)
        finally:
            server.stop()
    finally:
        emu.stop()


def open_page(chromium: Any, url: str, boards: int = BOARDS, width: int = 1700) -> tuple[Any, Any]:
    context = chromium.new_context(viewport={"width": width, "height": 1100})
    page = context.new_page()
    page.goto(url)
    page.wait_for_function(f"window.dashboard && window.dashboard.keys().length === {boards}", timeout=30_000)
    return context, page


@pytest.fixture
def page(chromium: Any, bench: Bench) -> Iterator[Any]:
    context, page = open_page(chromium, bench.dashboard.url)
    try:
        yield page
    finally:
        context.close()


def tiles(page: Any) -> dict[str, dict[str, Any]]:
    return page.evaluate("Object.fromEntries(window.dashboard.keys().map(k => [k, dashboard.tile(k)]))")


def chart_pixels(page: Any, key: str) -> Image.Image:
    png = page.locator(f'.tile[data-key="{key}"] .chart').screenshot()
    return Image.open(io.BytesIO(png)).convert("RGB")


def colour_pixels(image: Image.Image, rgb: tuple[int, int, int], tolerance: int = 8) -> int:
    pixels = np.asarray(image, dtype=np.int16)
    return int(np.all(np.abs(pixels - np.array(rgb)) <= tolerance, axis=-1).sum())


def health(page: Any, key: str) -> str:
    return str(page.locator(f'.tile[data-key="{key}"] .health').inner_text())


def test_every_tile_draws_new_samples_and_changes_on_screen(page: Any) -> None:
    before = tiles(page)
    shots = {key: chart_pixels(page, key) for key in before}
    t0 = time.monotonic()
    page.wait_for_timeout(1000)
    after = tiles(page)
    elapsed = time.monotonic() - t0
    later = {key: chart_pixels(page, key) for key in after}
    for key in before:
        drawn = after[key]["stats"]["drawn"] - before[key]["stats"]["drawn"]
        assert drawn >= 0.5 * RATE_HZ * elapsed, f"{key} drew {drawn} new samples in {elapsed:.2f} s"
        assert after[key]["lastTick"] > before[key]["lastTick"]
        assert ImageChops.difference(shots[key], later[key]).getbbox() is not None, f"{key} did not change"
        labels = after[key]["xLabels"]
        assert labels and all(float(v) >= 0 for v in labels), labels  # device seconds, never negative
    excited = after["0x10"]
    assert excited["state"]["mode"] == "excitation" and "PWM" in excited["readout"]


def test_the_compliance_tile_draws_r_F_on_the_force_axis_and_shows_x_d_ks_and_kI(page: Any) -> None:
    page.wait_for_function(
        f"dashboard.tile('{COMPLIANCE}').state.registers?.KS !== undefined", timeout=10_000
    )
    rf_points = f"""(() => {{ const u = dashboard.tileObject('{COMPLIANCE}').plot;
        const i = u.series.findIndex(s => s.id === 'r_F');
        return u.data[i].filter(v => v !== null && v !== undefined).length; }})()"""
    page.wait_for_function(f"{rf_points} > 50", timeout=10_000)  # half a second of samples drawn
    tile = page.evaluate(f"dashboard.tile('{COMPLIANCE}')")
    assert tile["state"]["mode"] == "compliance"
    readout = tile["readout"]
    assert f"x_d {TARGET_MM:.2f} mm" in readout and f"ks {KS_N_PER_MM:.3f} N/mm" in readout
    assert f"kI {KI:.3f} N/(mm s)" in readout and " r_F " in readout and "target" not in readout
    # read when the last frame has drawn some of the tail's samples: those that arrived since are in the
    # tail but not drawn yet, and a tail just pruned into a bucket may hold none that were drawn
    plotted = page.wait_for_function(
        f"""(() => {{ const u = dashboard.tileObject('{COMPLIANCE}').plot;
        const i = name => u.series.findIndex(s => s.id === name);
        const values = name => u.data[i(name)].filter(v => v !== null && v !== undefined);
        const {{ setpoint: sp, tick }} = dashboard.columns().raw;
        const drawnUntil = Math.max(...u.data[0].filter(v => v !== null));
        const tail = dashboard.tileObject('{COMPLIANCE}').tail;
        const drawn = tail.filter(r => r[tick] * {TICK_PERIOD_S} <= drawnUntil);
        if (!drawn.length) return null;
        return {{ rF: values('r_F'), rFScale: u.series[i('r_F')].scale, target: values('target'),
                  xd: values('x_d'), xdScale: u.series[i('x_d')].scale,
                  raw: drawn.map(r => r[sp]) }}; }})()""",
        timeout=10_000,
    ).json_value()
    assert plotted["rFScale"] == "N" and plotted["xdScale"] == "mm"  # r_F on the newton axis, x_d on mm
    # (more than 50 r_F points were drawn above; since then tail samples may have gone into buckets, which
    # draw fewer points for the same samples)
    assert plotted["rF"] and not plotted["target"]  # nothing on the position target's series
    assert plotted["raw"] and set(plotted["raw"]) <= set(plotted["rF"])  # the samples' r_F (N) is drawn
    assert plotted["xd"] and set(plotted["xd"]) == {TARGET_MM}
    assert page.evaluate("dashboard.tile('0x10').readout").count(" r_F ") == 0
    # the legend says which of the tile's lines its mode draws
    items = '.tile[data-key="{}"] .legend .item.unused'
    unused = "[...document.querySelectorAll('" + items + "')].map(e => e.dataset.series)"
    assert set(page.evaluate(unused.format(COMPLIANCE))) == {"target", "force_sp", "pwm_sp"}
    assert set(page.evaluate(unused.format("0x10"))) == {"target", "x_d", "force_sp", "r_F"}  # excitation


def test_a_paused_tile_s_cursor_reads_the_samples_the_run_database_holds(page: Any, bench: Bench) -> None:
    tile = page.locator('.tile[data-key="0x10"]')
    tile.locator(".pause").click()
    page.wait_for_function("dashboard.tile('0x10').exact > 200", timeout=10_000)
    page.wait_for_timeout(300)
    box = tile.locator(".chart .u-over").bounding_box()
    # the points under the mouse lie within the samples drawn: while the device clock is short of the
    # window (30 s), the samples fill only its left part and the cursor right of them reads the last one
    xs = page.evaluate(
        """fractions => { const p = dashboard.tileObject('0x10').plot, x = p.data[0].filter(Number.isFinite);
        return fractions.map(f => p.valToPos(x[0] + f * (x[x.length - 1] - x[0]), 'x')); }""",
        [0.3, 0.55, 0.8],
    )
    readings: list[Any] = []
    for x in xs:
        page.mouse.move(box["x"] + x, box["y"] + box["height"] / 2)
        before = readings[-1]["cursor"]["tick"] if readings else None  # a loaded page redraws late
        page.wait_for_function(
            "t => { const c = dashboard.tile('0x10').cursor; return c && c.tick !== t; }", arg=before
        )
        readings.append(page.evaluate("dashboard.tile('0x10')"))
    conn = sqlite3.connect(f"file:{bench.db}?mode=ro", uri=True)
    try:
        for reading in readings:
            cursor = reading["cursor"]
            offset = max(o for first, o in reading["timeline"] if first <= cursor["tick"])
            row = conn.execute(
                "SELECT position_mm, force_n, pwm FROM samples WHERE board = 16 AND tick = ?",
                (cursor["tick"] - offset,),
            ).fetchone()
            assert row is not None, cursor
            assert (cursor["position"], cursor["force"], cursor["pwm"]) == row  # exactly the stored sample
            text = reading["cursorText"]
            assert f"tick {cursor['tick'] - offset}" in text and f"position {row[0]:.3f} mm" in text
            assert f"force {row[1]:.2f} N" in text and f"PWM {row[2]:.0f}" in text
    finally:
        conn.close()
    assert len({r["cursor"]["tick"] for r in readings}) == 3
    frozen = page.evaluate("dashboard.tile('0x10').xRange")
    page.wait_for_timeout(600)
    assert page.evaluate("dashboard.tile('0x10').xRange") == frozen  # paused: the window stands still
    tile.locator(".pause").click()  # resume: live again
    page.wait_for_function("!dashboard.tile('0x10').paused")


def test_an_overrun_from_a_late_host_is_explained_and_says_how_late(page: Any, bench: Bench) -> None:
    assert bench.emulator.process is not None
    bench.emulator.process.send_signal(signal.SIGSTOP)  # the emulator's process not scheduled: ticks late
    time.sleep(0.2)
    bench.emulator.process.send_signal(signal.SIGCONT)
    page.wait_for_function("dashboard.tile('0x10').state.fault_names.includes('OVERRUN')", timeout=10_000)
    page.wait_for_function(
        "dashboard.tile('0x10').state.registers?.MAX_TICK_LATENESS_US > 10000", timeout=10_000
    )
    page.wait_for_timeout(400)
    faults = page.locator('.tile[data-key="0x10"] .faults')
    faults.locator("summary").first.click()
    text = faults.inner_text()
    assert "OVERRUN (warning)" in text and "the loop kept running" in text
    assert "not the controller" in text and "loaded machine" in text
    late_ms = page.evaluate("dashboard.tile('0x10').state.registers.MAX_TICK_LATENESS_US") / 1000
    assert f"started {late_ms:.1f} ms late" in text and late_ms > 10
    assert "pneumo-bench set --port URL --board 0x10 --clear-faults" in text
    assert page.locator('.tile[data-key="0x10"]').evaluate("el => el.classList.contains('warn')")
    assert page.evaluate("dashboard.tile('0x10').state.mode") == "excitation"  # a warning: it runs on


def test_a_dropped_websocket_resumes_with_no_gap_in_the_plot(page: Any) -> None:
    page.wait_for_timeout(500)
    before = tiles(page)
    reconnects = page.evaluate("window.dashboard.connection().reconnects")
    page.evaluate("window.dashboard.dropSocket(2000)")
    page.wait_for_timeout(300)
    assert page.evaluate("window.dashboard.connection().connected") is False
    page.wait_for_function(f"window.dashboard.connection().reconnects > {reconnects}", timeout=15_000)
    page.wait_for_function("window.dashboard.connection().connected", timeout=15_000)
    page.wait_for_timeout(1000)
    after = tiles(page)
    for key, tile in after.items():
        start, end = before[key]["lastTick"], tile["lastTick"]
        assert end - start >= 2.0 * RATE_HZ  # the outage is inside the range checked
        coverage = page.evaluate(f"window.dashboard.coverage('{key}', {start}, {end - 100})")
        recorded_losses = [g for g in tile["gaps"] if g[3] in ("link", "dropped")]
        unexplained = [
            (k, n) for k, n in coverage["short"]
            if not any(g[0] < (k + 1) * coverage["bucket_ticks"] and g[1] >= k * coverage["bucket_ticks"]
                       for g in recorded_losses)
        ]  # fmt: skip
        assert unexplained == [], f"{key}: buckets missing samples after the resume: {unexplained[:5]}"
        assert coverage["full"] >= 0.9 * (end - 100 - start) / coverage["bucket_ticks"] - 2
        assert tile["stats"]["lost"]["unrecorded"] == 0 and tile["stats"]["lost"]["unavailable"] == 0
        assert tile["stats"]["filled"] == 0  # the buffer had it all; the store was not needed
        assert tile["stats"]["resets"] == before[key]["stats"]["resets"]  # nothing drawn was thrown away


def test_the_emulator_killed_and_started_again_the_tile_resumes_with_its_history_and_the_outage_counted(
    page: Any, bench: Bench
) -> None:
    page.wait_for_timeout(500)
    before = tiles(page)
    bench.emulator.kill()  # as a crash, or an unplugged adapter: no goodbye
    down = time.monotonic()
    page.wait_for_function("dashboard.connection().link.state === 'down'", timeout=10_000)
    page.wait_for_timeout(300)
    assert all(t["stale"] for t in tiles(page).values())
    assert "LINK DOWN" in health(page, "0x10") and "reconnect" in health(page, "0x10")
    assert "boards unreachable" in page.locator("#link").inner_text()
    time.sleep(1.5)
    bench.emulator.start()  # the same --link: the dashboard finds it again
    page.wait_for_function("dashboard.connection().link.state === 'up'", timeout=30_000)
    page.wait_for_function(
        f"dashboard.tile('0x10').lastTick > {before['0x10']['lastTick']} + 100", timeout=15_000
    )
    page.wait_for_timeout(1000)
    downtime = time.monotonic() - down
    after = tiles(page)
    for key, tile in after.items():
        outages = [g for g in tile["gaps"] if g[3] == "outage"]
        assert len(outages) == 1, f"{key}: {tile['gaps']}"
        first, last, lost, _ = outages[0]
        assert first > before[key]["lastTick"] and lost == last - first + 1
        assert 1.0 * RATE_HZ <= lost <= (downtime + 1.0) * RATE_HZ
        assert tile["stats"]["lost"]["outage"] == lost and tile["state"]["outage_lost"] == lost
        assert tile["state"]["restarts"] == 1 and len(tile["timeline"]) == 2 and not tile["stale"]
        assert tile["stats"]["resets"] == before[key]["stats"]["resets"]  # the history stays drawn
        coverage = page.evaluate(f"dashboard.coverage('{key}', {first - 1000}, {first - 10})")
        assert coverage["full"] >= 0.9 * 990 / coverage["bucket_ticks"] - 2  # ...in full
        assert all(float(v) >= 0 for v in tile["xLabels"])
    assert "1 outage" in health(page, "0x10") and "device restarted 1x" in health(page, "0x10")
    band = (214, 214, 214)  # the outage's grey band over the white plot
    assert colour_pixels(chart_pixels(page, "0x10"), band, 6) > 300


def test_a_restarted_dashboard_reuses_its_token_and_the_open_tab_resumes_with_the_gap_counted(
    page: Any, bench: Bench
) -> None:
    token_file = bench.folder / "dashboard.token"
    token = token_file.read_text().strip()
    assert stat.S_IMODE(token_file.stat().st_mode) == 0o600 and token in bench.dashboard.url
    page.wait_for_timeout(300)
    before = tiles(page)
    assert bench.dashboard.stop() == 0  # SIGTERM, as Ctrl-C: a clean stop
    down = time.monotonic()
    page.wait_for_function("!window.dashboard.connection().connected", timeout=10_000)
    page.wait_for_timeout(300)
    assert all(t["stale"] for t in tiles(page).values())
    assert "server unreachable" in health(page, "0x10")
    time.sleep(1.5)
    bench.dashboard.args[-1] = str(bench.folder / "session-2.db")  # a new session database
    bench.dashboard.start()
    assert bench.dashboard.url.endswith(f"token={token}")  # the token kept in its file
    page.wait_for_function("window.dashboard.connection().connected", timeout=30_000)
    page.wait_for_timeout(1000)
    downtime = time.monotonic() - down
    for key, tile in tiles(page).items():
        unrecorded = [g for g in tile["gaps"] if g[3] == "unrecorded"]
        assert len(unrecorded) == 1, f"{key}: {tile['gaps']}"
        first, last, lost, _ = unrecorded[0]
        assert first >= before[key]["lastTick"] + 1
        assert lost == last - first + 1 and 1.0 * RATE_HZ <= lost <= (downtime + 1.0) * RATE_HZ
        assert tile["stats"]["lost"]["unrecorded"] == lost
        assert tile["lastTick"] > last and not tile["stale"]
        assert tile["stats"]["resets"] == before[key]["stats"]["resets"]  # the old samples stay drawn
    band = (255, 210, 171)  # the unrecorded gap's orange band over the white plot
    assert colour_pixels(chart_pixels(page, "0x10"), band) > 50


def test_a_page_of_another_origin_or_without_the_token_is_refused(chromium: Any, bench: Bench) -> None:
    context = chromium.new_context()
    page = context.new_page()
    bare = bench.dashboard.url.split("?")[0]
    token = bench.dashboard.url.split("token=")[1]
    response = page.goto(bare)
    assert response.status == 403 and "Not allowed" in page.content()
    opens = """url => new Promise(resolve => { const ws = new WebSocket(url);
        ws.onopen = () => { ws.close(); resolve('open'); };
        ws.onclose = e => resolve('closed ' + e.code); })"""
    ws_url = bare.replace("http://", "ws://") + f"ws?token={token}"
    with foreign_site() as other:
        page.goto(other)
        assert page.evaluate(opens, ws_url).startswith("closed")  # token right, Origin foreign
    page.goto(bare)
    assert page.evaluate(opens, ws_url.split("?")[0]).startswith("closed")  # own Origin, no token
    assert page.evaluate(opens, ws_url) == "open"  # and both together are let in
    context.close()


@pytest.fixture(scope="module")
def commanded(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DashboardProcess]:
    folder = tmp_path_factory.mktemp("commanded")
    with emulator(boards=2, speed="1") as info:
        server = DashboardProcess(["--port", info["pty"], "--enable-commands", "0x10"], None, free_port(),
                                  token_file=folder / "token").start()  # fmt: skip
        try:
            yield server
        finally:
            server.stop()


def test_a_clicked_command_is_read_back_from_the_board_and_a_closed_tab_lets_it_go_idle(
    chromium: Any, commanded: DashboardProcess
) -> None:
    context, page = open_page(chromium, commanded.url, boards=2, width=1300)
    tile = page.locator('.tile[data-key="0x10"]')
    assert page.locator('.tile[data-key="0x11"] .commands').is_hidden()  # not enabled: no controls
    tile.locator(".cmd-clear").click()
    page.wait_for_function("window.dashboard.tile('0x10').lastReply?.command === 'clear_faults'")
    tile.locator(".cmd-sp").fill("120")
    tile.locator(".cmd-sp-go").click()
    page.wait_for_function("window.dashboard.tile('0x10').lastReply?.command === 'setpoint'")
    tile.locator(".cmd-mode").select_option("position")
    tile.locator(".cmd-mode-go").click()
    page.wait_for_function("window.dashboard.tile('0x10').lastReply?.command === 'mode'")
    assert "read back MODE = 2" in tile.locator(".cmd-status").inner_text()
    reply = page.evaluate("window.dashboard.command('0x10', 'setpoint', {position_mm: 130})")
    assert reply["ok"] and reply["readback"] == {"POSITION_SETPOINT": 130.0}
    page.wait_for_function(
        "(() => { const s = window.dashboard.tile('0x10').state; return s.mode === 'position' && "
        "s.setpoint === 130 && s.holder === window.dashboard.tab; })()",
        timeout=10_000,
    )  # the board's own telemetry says so too
    page.wait_for_function("dashboard.tile('0x10').readout.includes('target 130.00 mm')")
    assert "(this tab)" in tile.locator(".owner").inner_text()
    refused = page.evaluate("window.dashboard.command('0x11', 'mode', {mode: 'position'})")
    assert refused["error"]["code"] == "COMMANDS_DISABLED"
    page.wait_for_timeout(4000)  # longer than the lease: the open tab keeps renewing it
    assert page.evaluate("window.dashboard.tile('0x10').state.mode") == "position"
    context.close()  # the tab goes away: nobody renews
    watcher = chromium.new_context()
    other = watcher.new_page()
    other.goto(commanded.url)
    try:
        other.wait_for_function(
            "(() => { const s = window.dashboard && window.dashboard.tile('0x10')?.state; "
            "return s && s.mode === 'idle' && s.lease === 'lapsed'; })()",
            timeout=10_000,
        )
    finally:
        state = other.evaluate("window.dashboard && window.dashboard.tile('0x10')?.state")
        watcher.close()
    assert state["holder"] is None, state


def test_the_runs_viewer_overlays_runs_of_two_boards_and_exports_the_window_as_csv_and_png(
    chromium: Any, bench: Bench, tmp_path: Path
) -> None:
    from test_dashboard_runs_cli import write_run

    root = bench.folder / "paper-1"  # under the folder the viewer serves (where the dashboard runs)
    root.mkdir(exist_ok=True)
    (root / "campaign.json").write_text("{}")
    runs = root / "runs"
    sim = runs / "simulation" / "position_step.r1.db"
    write_run(sim, "simulation/position_step/r1", range(0, 3000), step_at=1000)
    write_run(runs / "experiment" / "position_step.r1.db", "experiment/position_step/r1", range(0, 3000),
              scale=0.8, gap_at=1500, board=0x11, step_at=1200)  # fmt: skip
    context = chromium.new_context(viewport={"width": 1300, "height": 1000}, accept_downloads=True)
    page = context.new_page()
    page.goto(bench.dashboard.url)
    page.click("#show-runs")
    page.fill("#runs-path", str(root))
    page.click("#runs-form button[type=submit]")
    page.wait_for_function("document.querySelectorAll('#runs-table tbody tr').length === 2")
    page.fill("#runs-filter", "experiment 0x11")
    assert page.evaluate("dashboard.runs.shown()") == 1
    page.fill("#runs-filter", "")
    page.locator("#runs-table tbody input").nth(0).check()
    page.locator("#runs-table tbody input").nth(1).check()
    page.wait_for_function("document.querySelector('#runs-chart .u-title')?.textContent.includes(' vs ')")
    legend = page.evaluate("dashboard.runs.legend()")
    assert any("0x10 · position_mm" in s for s in legend) and any("0x11 · position_mm" in s for s in legend)
    assert any("pwm" in s for s in legend)
    page.select_option("#runs-align", "step")
    page.wait_for_function("dashboard.runs.info().includes('step at 10.00 s')")
    assert "step at 12.00 s" in page.evaluate("dashboard.runs.info()")
    page.evaluate("dashboard.runs.setRange(-2, 5)")  # the window the CSV is cut to: 2 s before each step
    window = page.evaluate("dashboard.runs.window()")
    assert window == [-2, 5]
    urls = page.evaluate("dashboard.runs.csvUrls()")
    fetched = page.evaluate("urls => Promise.all(urls.map(u => fetch(u.url).then(r => r.text())))", urls)
    # what `pneumo-bench export --csv` writes of the simulation run, cut to the same window of its time
    out = tmp_path / "export"
    subprocess.run([sys.executable, "-m", "bench", "export", str(sim), "--csv", "--out", str(out)],
                   check=True, cwd=REPO, env={**os.environ, "PYTHONPATH": str(REPO)})  # fmt: skip
    exported = list(csv.reader(io.StringIO((out / "position_step.r1-run1.csv").read_text())))
    header = exported[0]
    t = header.index("time_s")
    wanted = [header] + [row for row in exported[1:] if 10.0 - 2 <= float(row[t]) <= 10.0 + 5]
    (viewer_csv,) = [text for u, text in zip(urls, fetched, strict=True) if "simulation" in u["url"]]
    assert list(csv.reader(io.StringIO(viewer_csv))) == wanted and len(wanted) == 1 + 701
    png = page.evaluate("dashboard.runs.png()")
    image = Image.open(io.BytesIO(base64.b64decode(png.split(",", 1)[1]))).convert("RGB")
    chart = page.locator("#runs-chart canvas").first.bounding_box()
    legend_area = image.crop((0, int(chart["height"]) + 40, image.width, image.height))
    assert colour_pixels(legend_area, (31, 119, 180), 10) > 20  # the first run's swatches, drawn
    assert colour_pixels(legend_area, (214, 39, 40), 10) > 20  # the second run's
    with page.expect_download() as download:
        page.click("#runs-png")
    assert Path(download.value.path()).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    page.fill("#runs-path", str(tmp_path / "nowhere"))
    page.click("#runs-form button[type=submit]")
    page.wait_for_function("document.querySelector('#runs-error').textContent.length > 0")
    context.close()


CAMPAIGN = """
[campaign]
name = "panel"
seed = 2
[columns.simulation]
plant = "linear"
registers = { FORCE_LIMIT = 0 }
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
duration_s = 40.0
settle_s = 1.0
[[experiment]]
name = "fstep"
kind = "force_step"
columns = ["simulation"]
clamp_mm = 30.0
target_n = 30.0
pre_s = 0.5
duration_s = 40.0
"""


def test_the_campaign_panel_follows_a_short_campaign_to_its_scorecard(chromium: Any, tmp_path: Path) -> None:
    (tmp_path / "panel.toml").write_text(CAMPAIGN)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(REPO), "XDG_CONFIG_HOME": str(tmp_path / "config")}
    env.pop("PNEUMO_DASHBOARD_TOKEN", None)
    port = free_port()
    argv = [sys.executable, "-m", "bench", "campaign", "run", "panel.toml", "--out", str(out),
            "--dashboard", f"127.0.0.1:{port}", "--dashboard-linger", "120"]  # fmt: skip
    process = subprocess.Popen(argv, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)  # fmt: skip
    try:
        assert process.stderr is not None
        url = ""
        while not url:
            line = process.stderr.readline()
            assert line, f"the campaign ended before serving its page (exit {process.poll()})"
            if line.startswith("dashboard: http://"):
                url = line.split(" ", 1)[1].strip()
        context = chromium.new_context(viewport={"width": 1400, "height": 1000})
        page = context.new_page()
        page.goto(url)
        page.click("#show-runs")  # the runs list, open while the campaign runs, fills in by itself
        page.wait_for_function("dashboard.campaign() !== null", timeout=30_000)
        page.click("#show-campaign")
        page.wait_for_function("dashboard.campaign().state === 'finished'", timeout=120_000)
        page.wait_for_function("dashboard.campaign().result !== null", timeout=30_000)
        panel = page.evaluate("dashboard.campaign()")
        running = [h for h in panel["heads"] if re.search(r"run [12] of 2 — simulation/", h)]
        assert running, panel["heads"]  # while a run ran, the panel said which, of how many
        assert any("column simulation, kind" in h for h in running)
        summary = json.loads((out / "summary.json").read_text())
        counts = summary["scorecard"]
        score = page.locator("#cp-score").inner_text()
        assert f"Scorecard: {counts['passed']} of {counts['total']} figures" in score
        assert page.locator("#cp-checks tbody tr").count() == counts["total"]
        assert [r["state"] for r in panel["runs"]] == ["completed", "completed"]
        assert all(r["verdict"] in ("ok", "FAIL") and r["summary"] for r in panel["runs"])
        assert page.locator('#cp-runs tr[data-key="simulation/pstep/r1"] td').nth(6).inner_text() != ""
        report = page.evaluate("fetch('/report/report.html').then(r => r.status)")
        assert report == 200 and page.locator("#cp-result a", has_text="html").count() == 1
        page.wait_for_function("dashboard.runs.rows().length === 2", timeout=15_000)
        context.close()
        assert process.poll() is None  # the page stays after the campaign ...
        process.send_signal(signal.SIGINT)  # ... until Ctrl-C
        stdout, _ = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert process.returncode == 0
    assert stdout.strip().splitlines()[-1] == f"report: {out / 'report.md'}"
