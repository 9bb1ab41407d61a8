"""The dashboard in a real headless Chromium: 8 boards at 100 Hz, every tile drawing new samples and
changing on screen, a dropped websocket resumed with no gap, a restarted server's gap drawn and counted,
a command clicked and read back, a foreign origin and a missing token refused, the runs viewer."""

from __future__ import annotations

import asyncio
import io
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from dashboard_browser import DashboardProcess, foreign_site, free_port
from dashboard_helpers import emulator
from PIL import Image, ImageChops

from bench.client import BoardClient
from protocol.constants import Mode

TOKEN = "browser-test-token-0123456789"
BOARDS = 8
RATE_HZ = 100


def set_in_motion(pty: str, boards: list[int]) -> None:
    """Square-wave excitation on every board, each its own period, with the host watchdog off: the boards
    keep moving whatever host is attached (the dashboard here only watches them)."""

    async def configure() -> None:
        async with await BoardClient.connect(pty) as client:
            for i, board in enumerate(boards):
                await client.write(board, {"MODE": int(Mode.IDLE)})
                await client.write(board, {"CLEAR_FAULTS": 255})
                await client.write(board, {"WATCHDOG_MS": 0, "EXC_KIND": 1, "SQUARE_PERIOD": 40 + 6 * i,
                                           "SQUARE_AMPLITUDE": 45, "SQUARE_OFFSET": 0})  # fmt: skip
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


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[DashboardProcess]:
    runs_root = tmp_path_factory.mktemp("runs")  # the runs viewer serves only what lies under its folder
    with emulator(boards=BOARDS, speed="1") as info:
        boards = [int(b, 0) if isinstance(b, str) else int(b) for b in info["boards"]]
        set_in_motion(info["pty"], boards)
        server = DashboardProcess(["--port", info["pty"], "--stream-boards", ",".join(map(hex, boards)),
                                   "--runs", str(runs_root)], TOKEN, free_port()).start()  # fmt: skip
        server.runs_root = runs_root  # type: ignore[attr-defined]
        try:
            yield server
        finally:
            server.stop()


@pytest.fixture
def page(chromium: Any, live: DashboardProcess) -> Iterator[Any]:
    context = chromium.new_context(viewport={"width": 1600, "height": 1000})
    page = context.new_page()
    page.goto(live.url)
    page.wait_for_function(f"window.dashboard && window.dashboard.keys().length === {BOARDS}", timeout=30_000)
    try:
        yield page
    finally:
        context.close()


def tiles(page: Any) -> dict[str, dict[str, Any]]:
    return page.evaluate("Object.fromEntries(window.dashboard.keys().map(k => [k, dashboard.tile(k)]))")


def chart_pixels(page: Any, key: str) -> Image.Image:
    png = page.locator(f'.tile[data-key="{key}"] .chart').screenshot()
    return Image.open(io.BytesIO(png)).convert("RGB")


def test_eight_boards_at_100_hz_every_tile_draws_new_samples_and_changes_on_screen(page: Any) -> None:
    before = tiles(page)
    shots = {key: chart_pixels(page, key) for key in before}
    t0 = time.monotonic()
    page.wait_for_timeout(1000)
    after = tiles(page)
    elapsed = time.monotonic() - t0
    later = {key: chart_pixels(page, key) for key in after}
    for key in before:
        drawn = after[key]["stats"]["drawn"] - before[key]["stats"]["drawn"]
        assert drawn >= 0.6 * RATE_HZ * elapsed, f"{key} drew {drawn} new samples in {elapsed:.2f} s"
        assert after[key]["lastTick"] > before[key]["lastTick"]
        difference = ImageChops.difference(shots[key], later[key]).getbbox()
        assert difference is not None, f"the chart of {key} did not change in a second"
    assert page.evaluate("window.dashboard.fps()") >= 15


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


def test_a_restarted_server_s_gap_is_drawn_and_counted(page: Any, live: DashboardProcess) -> None:
    before = tiles(page)
    assert live.stop() == 0  # SIGTERM, as Ctrl-C: a clean stop
    down = time.monotonic()
    page.wait_for_function("!window.dashboard.connection().connected", timeout=10_000)
    page.wait_for_timeout(200)
    assert all(t["stale"] for t in tiles(page).values())  # greyed while the server is away
    time.sleep(1.5)
    live.start()
    page.wait_for_function("window.dashboard.connection().connected", timeout=20_000)
    page.wait_for_timeout(1000)
    downtime = time.monotonic() - down
    after = tiles(page)
    for key, tile in after.items():
        unrecorded = [g for g in tile["gaps"] if g[3] == "unrecorded"]
        assert len(unrecorded) == 1, f"{key}: {tile['gaps']}"
        first, last, lost, _ = unrecorded[0]
        assert first == before[key]["lastTick"] + 1 or first > before[key]["lastTick"]
        assert lost == last - first + 1 and 1.0 * RATE_HZ <= lost <= (downtime + 1.0) * RATE_HZ
        assert tile["stats"]["lost"]["unrecorded"] == lost and tile["stats"]["gaps"] >= 1
        assert tile["lastTick"] > last and not tile["stale"]
        assert tile["stats"]["resets"] == before[key]["stats"]["resets"]  # the old samples stay drawn
    band = (255, 210, 171)  # the unrecorded gap's orange band over the white plot
    pixels = np.asarray(chart_pixels(page, "0x10"), dtype=np.int16)
    assert int(np.all(np.abs(pixels - np.array(band)) <= 8, axis=-1).sum()) > 50


@pytest.fixture(scope="module")
def commanded() -> Iterator[DashboardProcess]:
    with emulator(boards=2, speed="1") as info:
        server = DashboardProcess(["--port", info["pty"], "--stream-boards", "0x10,0x11",
                                   "--enable-commands", "0x10"], TOKEN, free_port()).start()  # fmt: skip
        try:
            yield server
        finally:
            server.stop()


def test_a_clicked_command_is_read_back_from_the_board_and_a_closed_tab_lets_it_go_idle(
    chromium: Any, commanded: DashboardProcess
) -> None:
    context = chromium.new_context(viewport={"width": 1300, "height": 900})
    page = context.new_page()
    page.goto(commanded.url)
    page.wait_for_function("window.dashboard && window.dashboard.keys().length === 2", timeout=30_000)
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


def test_a_page_of_another_origin_or_without_the_token_is_refused(
    chromium: Any, live: DashboardProcess
) -> None:
    context = chromium.new_context()
    page = context.new_page()
    bare = live.url.split("?")[0]
    response = page.goto(bare)
    assert response.status == 403 and "Not allowed" in page.content()
    opens = """url => new Promise(resolve => { const ws = new WebSocket(url);
        ws.onopen = () => { ws.close(); resolve('open'); };
        ws.onclose = e => resolve('closed ' + e.code); })"""
    ws_url = bare.replace("http://", "ws://") + f"ws?token={TOKEN}"
    with foreign_site() as other:
        page.goto(other)
        assert page.evaluate(opens, ws_url).startswith("closed")  # token right, Origin foreign
    page.goto(bare)
    assert page.evaluate(opens, ws_url.split("?")[0]).startswith("closed")  # own Origin, no token
    assert page.evaluate(opens, ws_url) == "open"  # and both together are let in
    context.close()


def test_the_runs_viewer_overlays_two_runs_and_exports_a_png(
    chromium: Any, live: DashboardProcess, tmp_path: Path
) -> None:
    from test_dashboard_runs_cli import write_run

    root = live.runs_root / "paper-1"  # type: ignore[attr-defined]
    root.mkdir()
    (root / "campaign.json").write_text("{}")
    runs = root / "runs"
    write_run(runs / "simulation" / "position_step.r1.db", "simulation/position_step/r1", range(0, 3000))
    write_run(runs / "experiment" / "position_step.r1.db", "experiment/position_step/r1", range(0, 3000),
              scale=0.8, gap_at=1500)  # fmt: skip
    context = chromium.new_context(viewport={"width": 1300, "height": 900}, accept_downloads=True)
    page = context.new_page()
    page.goto(live.url)
    page.click("#show-runs")
    page.fill("#runs-path", str(root))
    page.click("#runs-form button")
    page.wait_for_function("document.querySelectorAll('#runs-table tbody tr').length === 2")
    page.locator('input[name="run-a"]').nth(0).check()
    page.locator('input[name="run-b"]').nth(1).check()
    page.wait_for_function("document.querySelector('#runs-chart .u-title')?.textContent.includes(' vs ')")
    with page.expect_download() as download:
        page.click("#runs-png")
    png = Path(download.value.path()).read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    image = Image.open(io.BytesIO(png))
    assert image.width >= 500 and image.height >= 420
    colours = np.unique(np.asarray(image.convert("RGB")).reshape(-1, 3), axis=0)
    assert len(colours) > 10  # the plot, not a blank canvas
    page.fill("#runs-path", str(tmp_path / "nowhere"))  # outside the viewer's folder: as if it did not exist
    page.click("#runs-form button")
    page.wait_for_function("document.querySelector('#runs-error').textContent.includes('no results folder')")
    context.close()
