"""Live dashboard: tick-to-screen latency, page frame rate and server CPU, 8 and 16 boards at 100 Hz.

For each board count: the built-in emulator (subprocess, pty, real time, 100 Hz telemetry, every board in
square-wave excitation so every plot moves), the bench client and the dashboard's embedded source (record
stream: run database first, then the hub) served by uvicorn in this process, and a real headless Chromium
(Debian's, through Playwright, as the browser tests) showing the page with every tile on screen.

- Tick-to-screen latency: the page reports, for every sample it drew, the host's receive stamp of the
  sample (taken when the record stream hands it to the dashboard, right after the run database queued it;
  Unix ms) and the time its uPlot draw hook ran (``performance.timeOrigin + performance.now()``, same
  clock). p50 and p99 over all boards. Baseline in the same run: device tick to that host stamp, as
  ``bench_mqtt.py`` measures it (device time reconstructed as the lower envelope of stamp - tick * Ts).
- Page frame rate: the page's own count of redraw passes per second (it aims at 20 whatever the input);
  beside it the browser's bare requestAnimationFrame rate on an empty page.
- Server CPU per board: this process's CPU time (every thread: client, store writer, hub, uvicorn) over the
  measured seconds, per board, in % of one core. Baseline in the same run: the same boards streamed and
  recorded the same way with no dashboard (no hub, no server, no page).

Usage: ``python benchmarks/bench_dashboard.py [--quick] [--seconds S] [--boards 8,16]``. The last line is
one JSON object: ``boards`` (the largest count), ``tick_to_screen_p99_ms`` and ``server_cpu_pct_per_board``
(the worst over the counts), ``page_fps`` (the lowest), and ``by_boards`` with every figure of each count.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import time
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
for extra in (REPO_ROOT, REPO_ROOT / "tests" / "dashboard"):
    if str(extra) not in sys.path:
        sys.path.insert(0, str(extra))

from dashboard_browser import CHROMIUM, CHROMIUM_ARGS, check_versions  # noqa: E402

from bench.client import BoardClient  # noqa: E402
from bench.dashboard.app import DashboardApp  # noqa: E402
from bench.dashboard.embedded import EmbeddedSource  # noqa: E402
from bench.dashboard.hub import DashboardHub  # noqa: E402
from bench.dashboard.security import Guard, HttpAddress, new_token  # noqa: E402
from bench.dashboard.server import serve  # noqa: E402
from bench.launcher import start_builtin_emulator  # noqa: E402
from bench.recording import RecordStream, RunRecorder  # noqa: E402
from bench.store import RunStore, SampleWriter, run_metadata  # noqa: E402
from protocol.constants import Mode  # noqa: E402

SECONDS = 20.0
QUICK_SECONDS = 8.0
BASELINE_SECONDS = 8.0
QUICK_BASELINE_SECONDS = 4.0
WARMUP_S = 3.0
RATE_HZ = 100
MS = 1000.0
GOAL_P99_MS = 150.0
GOAL_FPS = 15.0
DRAW_TARGET_FPS = 20.0
waits_names = ("host_to_frame", "frame_to_page", "page_to_draw")


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0..100)."""
    ordered = sorted(values)
    rank = max(0, min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1))))
    return ordered[rank]


async def set_in_motion(client: BoardClient, boards: list[int]) -> None:
    for i, board in enumerate(boards):
        await client.write(board, {"MODE": int(Mode.IDLE)})
        await client.write(board, {"CLEAR_FAULTS": 255})
        await client.write(board, {"WATCHDOG_MS": 0, "EXC_KIND": 1, "SQUARE_PERIOD": 40 + 6 * i,
                                   "SQUARE_AMPLITUDE": 45, "SQUARE_OFFSET": 0})  # fmt: skip
        await client.write(board, {"MODE": int(Mode.EXCITATION)})


async def baseline_cpu(client: BoardClient, boards: list[int], seconds: float, tmp: Path) -> dict[str, float]:
    """The same boards streamed and recorded (run database first, then an empty record stream), no
    dashboard: CPU of this process, and device-tick-to-host latency from the same kind of host stamp."""
    path = tmp / f"baseline-{len(boards)}.db"
    store = RunStore.create(path)
    run_id = store.start_run("baseline", run_metadata(port="bench", boards={}), tick_s=client.tick_s)
    writer = SampleWriter(path, run_id, tick_s=client.tick_s)
    stamps: list[tuple[int, float]] = []
    stream = RecordStream()
    stream.subscribe(lambda record: stamps.append((getattr(record, "tick", -1), time.time())))
    recorder = RunRecorder(writer, stream)
    await client.configure_stream(1, boards)

    streams = [client.telemetry(b) for b in boards]

    async def pump(telemetry: Any) -> None:
        async for sample in telemetry:
            recorder.offer(sample)

    async def keep_time() -> None:
        while True:
            await asyncio.sleep(0.1)
            await client.device_tick()

    tasks = [asyncio.create_task(pump(t)) for t in streams] + [asyncio.create_task(keep_time())]
    await asyncio.sleep(1.0)
    stamps.clear()
    cpu0, wall0 = time.process_time(), time.monotonic()
    await asyncio.sleep(seconds)
    cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
    for task in tasks:
        task.cancel()
    await asyncio.gather(*tasks, return_exceptions=True)
    for telemetry in streams:
        telemetry.close()
    await client.configure_stream(0, [])
    writer.close()
    store.finish_run(run_id, "completed")
    store.close()
    ticks = [(t, s) for t, s in stamps if t >= 0]
    t0 = min(s - t * client.tick_s for t, s in ticks)
    device_ms = [(s - (t0 + t * client.tick_s)) * MS for t, s in ticks]
    return {
        "cpu_pct_per_board": 100.0 * cpu / wall / len(boards),
        "device_to_host_p50_ms": percentile(device_ms, 50),
        "device_to_host_p99_ms": percentile(device_ms, 99),
        "samples_per_s": len(ticks) / wall,
    }


async def dashboard_run(
    n_boards: int, seconds: float, baseline_s: float, browser: Any, tmp: Path
) -> dict[str, Any]:
    async with (
        start_builtin_emulator(plant="nonlinear", boards=n_boards, seed=11, speed=1.0) as (url, handle),
        await BoardClient.connect(url) as client,
    ):
        boards = list(handle.boards)
        await set_in_motion(client, boards)
        base = await baseline_cpu(client, boards, baseline_s, tmp)
        hub = DashboardHub(tick_s=client.tick_s, title=f"benchmark, {n_boards} boards")
        address = HttpAddress("127.0.0.1", 0)
        app = DashboardApp(hub, Guard(new_token(), address))
        source = EmbeddedSource(client, hub, tuple(boards), db_path=tmp / f"dashboard-{n_boards}.db")
        stop = asyncio.Event()
        async with serve(app, address) as running:
            task = asyncio.create_task(source.run(stop))
            rows = 4 if n_boards > 8 else 2
            context = await browser.new_context(viewport={"width": 1700, "height": 130 + 300 * rows})
            page = await context.new_page()
            await page.goto(running.url)
            await page.wait_for_function(f"window.dashboard && window.dashboard.keys().length === {n_boards}",
                                         timeout=60_000)  # fmt: skip
            await asyncio.sleep(WARMUP_S)
            await page.evaluate("window.dashboard.latency()")  # start the stamps afresh
            draws0 = await page.evaluate("window.dashboard.draws()")
            draw_ms0 = await page.evaluate("window.dashboard.drawMs()")
            fps: list[float] = []
            cpu0, wall0 = time.process_time(), time.monotonic()
            end = wall0 + seconds
            while time.monotonic() < end:
                await asyncio.sleep(1.0)
                fps.append(await page.evaluate("window.dashboard.fps()"))
            cpu, wall = time.process_time() - cpu0, time.monotonic() - wall0
            stamps = await page.evaluate("window.dashboard.latency()")
            draws = await page.evaluate("window.dashboard.draws()") - draws0
            draw_ms = await page.evaluate("window.dashboard.drawMs()") - draw_ms0
            tiles = await page.evaluate("window.dashboard.keys().map(k => window.dashboard.tile(k).stats)")
            await context.close()
            stop.set()
            await task
        source.cleanup()
    latency_ms = [d - r for r, d in zip(stamps["rx"], stamps["draw"], strict=True)]
    waits = {
        "host_to_frame": [s - r for r, s in zip(stamps["rx"], stamps["sent"], strict=True)],
        "frame_to_page": [v - s for s, v in zip(stamps["sent"], stamps["recv"], strict=True)],
        "page_to_draw": [d - v for v, d in zip(stamps["recv"], stamps["draw"], strict=True)],
    }
    cpu_per_board = 100.0 * cpu / wall / n_boards
    return {
        "boards": n_boards,
        "seconds": round(wall, 2),
        "samples_drawn": len(latency_ms),
        "samples_drawn_per_s_per_board": round(len(latency_ms) / wall / n_boards, 1),
        "tick_to_screen_p50_ms": round(percentile(latency_ms, 50), 2),
        "tick_to_screen_p99_ms": round(percentile(latency_ms, 99), 2),
        "tick_to_screen_max_ms": round(max(latency_ms), 2),
        **{f"{name}_p50_ms": round(percentile(v, 50), 2) for name, v in waits.items()},
        **{f"{name}_p99_ms": round(percentile(v, 99), 2) for name, v in waits.items()},
        "baseline_device_to_host_p50_ms": round(base["device_to_host_p50_ms"], 3),
        "baseline_device_to_host_p99_ms": round(base["device_to_host_p99_ms"], 3),
        "page_fps": round(sum(fps) / len(fps), 1),
        "page_fps_min": round(min(fps), 1),
        "page_tile_draws_per_s": round(draws / wall, 1),
        "page_ms_per_tile_draw": round(draw_ms / max(draws, 1), 2),
        "server_cpu_pct_per_board": round(cpu_per_board, 2),
        "baseline_cpu_pct_per_board": round(base["cpu_pct_per_board"], 2),
        "cpu_ratio_vs_baseline": round(cpu_per_board / max(base["cpu_pct_per_board"], 1e-6), 2),
        "lost_samples": sum(
            t["lost"]["link"] + t["lost"]["dropped"] + t["lost"]["unrecorded"] for t in tiles
        ),
        "stamps_dropped": stamps["dropped"],
    }


async def raf_rate(browser: Any) -> float:
    """The browser's bare requestAnimationFrame rate on an empty page (the ceiling of any page's)."""
    context = await browser.new_context()
    page = await context.new_page()
    await page.set_content("<p>idle</p>")
    rate = await page.evaluate(
        """() => new Promise(resolve => { let n = 0; const t0 = performance.now();
           const step = t => { n++; if (t - t0 < 2000) requestAnimationFrame(step);
                               else resolve(n * 1000 / (t - t0)); };
           requestAnimationFrame(step); })"""
    )
    await context.close()
    return float(rate)


def report(r: dict[str, Any], raf: float) -> list[str]:
    """The human-readable lines of one board count, each figure beside its goal or baseline."""
    split = ", ".join(
        f"{name.replace('_', ' ')} p50 {r[name + '_p50_ms']:.1f} / p99 {r[name + '_p99_ms']:.1f} ms"
        for name in waits_names
    )
    return [
        f"{r['boards']} boards at {RATE_HZ} Hz for {r['seconds']:.1f} s: the page drew {r['samples_drawn']} "
        f"samples ({r['samples_drawn_per_s_per_board']}/s per board), {r['lost_samples']} lost",
        f"  tick-to-screen (host receive -> page draw): p50 {r['tick_to_screen_p50_ms']:.1f} ms, "
        f"p99 {r['tick_to_screen_p99_ms']:.1f} ms (goal < {GOAL_P99_MS:.0f}), "
        f"max {r['tick_to_screen_max_ms']:.1f} ms",
        f"    of which: {split}",
        f"    baseline device tick -> host: p50 {r['baseline_device_to_host_p50_ms']:.2f} ms, "
        f"p99 {r['baseline_device_to_host_p99_ms']:.2f} ms",
        f"  page: {r['page_fps']:.1f} fps per tile (min {r['page_fps_min']:.1f}; goal >= {GOAL_FPS:.0f}); "
        f"{r['page_fps'] / DRAW_TARGET_FPS:.2f} of the server's {DRAW_TARGET_FPS:.0f} frames/s, "
        f"{r['page_fps'] / raf:.2f} of the bare rAF rate; "
        f"{r['page_ms_per_tile_draw']:.2f} ms of script per tile",
        f"  server CPU {r['server_cpu_pct_per_board']:.2f} % of a core per board (the whole host process); "
        f"baseline without the dashboard {r['baseline_cpu_pct_per_board']:.2f} %; "
        f"ratio {r['cpu_ratio_vs_baseline']:.2f}",
    ]


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_SECONDS:.0f} s per board count")
    parser.add_argument(
        "--seconds", type=float, help=f"measured seconds per board count (default {SECONDS:.0f})"
    )
    parser.add_argument("--boards", default="8,16", help="board counts (default %(default)s)")
    args = parser.parse_args()
    try:
        counts = [int(x) for x in args.boards.split(",")]
        if not counts or any(not 1 <= n <= 16 for n in counts):
            raise ValueError
    except ValueError:
        print(f"bench_dashboard: --boards takes counts of 1..16 separated by commas, got {args.boards!r}")
        raise SystemExit(2) from None
    seconds = args.seconds or (QUICK_SECONDS if args.quick else SECONDS)
    baseline_s = QUICK_BASELINE_SECONDS if args.quick else BASELINE_SECONDS
    playwright_version, chromium_major = check_versions()
    import tempfile

    from playwright.async_api import async_playwright

    results = []
    async with async_playwright() as pw:
        browser = await pw.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
        raf = await raf_rate(browser)
        with tempfile.TemporaryDirectory() as tmp:
            for n in counts:
                results.append(await dashboard_run(n, seconds, baseline_s, browser, Path(tmp)))
        version = browser.version
        await browser.close()
    print(f"Chromium {version} (headless, Playwright {playwright_version}); bare rAF rate {raf:.0f}/s")
    for r in results:
        print("\n".join(report(r, raf)))
    worst = {
        "boards": max(r["boards"] for r in results),
        "tick_to_screen_p50_ms": max(r["tick_to_screen_p50_ms"] for r in results),
        "tick_to_screen_p99_ms": max(r["tick_to_screen_p99_ms"] for r in results),
        "page_fps": min(r["page_fps"] for r in results),
        "server_cpu_pct_per_board": max(r["server_cpu_pct_per_board"] for r in results),
        "baseline_cpu_pct_per_board": max(r["baseline_cpu_pct_per_board"] for r in results),
        "raf_fps": round(raf, 1),
        "chromium_major": chromium_major,
        "by_boards": {str(r["boards"]): r for r in results},
    }
    print(json.dumps(worst))


if __name__ == "__main__":
    asyncio.run(main())
