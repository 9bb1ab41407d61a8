"""Live dashboard: tick-to-screen latency from the device tick, page frame rate, server CPU; 8 and 16 boards.

For each board count: the built-in emulator (subprocess, unpaced pty on a --link, real time, 100 Hz
telemetry, every board in square-wave excitation with its rod clamped, so every plot moves), ``pneumo-bench
dashboard --port LINK`` as its own process, as a user starts it, and a real headless Chromium (Debian's,
through Playwright, as the browser tests) showing the page with every tile on screen. The repeats alternate
with a baseline that streams and records the same boards without a dashboard (this process, the same
client and recorder code), in the same emulator; latencies are over all the samples, fps over all the
seconds, CPU the median over the repeats.

- **Tick-to-screen, from the device tick.** The emulator runs with ``--tick-stamps`` (off by default;
  emulator/devicetime/stamps.py): right before each tick it writes the tick's index and ``time.time()`` to a
  file, a side channel that changes nothing on the wire. The page records, for every sample it draws, the
  sample's tick and when its uPlot draw ran (``performance.timeOrigin + performance.now()``); the page's
  clock is set against this process's before and after each measurement. Latency = draw - stamp of the
  sample's tick, p50 and p99 over every sample of every board, with the split: device tick to host receive
  (the same stamp, the host's receive time), host to the frame that carried it, frame to page, page to draw.
  Baseline: device tick to host receive without a dashboard (what any host program sees).
- **Page frame rate.** The page counts each second how often each tile was redrawn (it aims at the server's
  20 frames a second whatever the telemetry rate): the mean and the worst second of the measured seconds,
  beside the browser's bare requestAnimationFrame rate on an empty page.
- **Server CPU per board.** The dashboard process's CPU time (client, store writer, hub, uvicorn: every
  thread) over the measured seconds, per board, in % of one core; baseline: the same boards streamed and
  recorded the same way with no dashboard (this process's CPU time).

The link is an unpaced pty. A real 115200 baud UART carries at most 7 boards at 100 Hz (telemetry frames
of up to 4 board-samples, docs/protocol.md): the figure says so beside it.

Usage: ``python benchmarks/bench_dashboard.py [--quick] [--seconds S] [--repeats N] [--boards 8,16]``. The
last line is one JSON object: ``boards`` (the largest count), ``tick_to_screen_p50_ms`` /
``tick_to_screen_p99_ms``, ``page_fps`` (mean) and ``page_fps_worst_second``, ``server_cpu_pct_per_board``
(the worst board count of each), and ``by_boards`` with every figure of each count.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[1]
for extra in (REPO_ROOT, REPO_ROOT / "tests" / "dashboard"):
    if str(extra) not in sys.path:
        sys.path.insert(0, str(extra))

from dashboard_browser import CHROMIUM, CHROMIUM_ARGS, DashboardProcess, check_versions, free_port  # noqa: E402

from bench.client import BoardClient  # noqa: E402
from bench.launcher import start_builtin_emulator  # noqa: E402
from bench.recording import RecordStream, RunRecorder  # noqa: E402
from bench.store import RunStore, SampleWriter, run_metadata  # noqa: E402
from emulator.devicetime.stamps import read_tick_stamps  # noqa: E402
from protocol.constants import (  # noqa: E402
    BOARD_SAMPLE_SIZE,
    COBS_OVERHEAD,
    CRC_SIZE,
    DEFAULT_BAUD,
    HEADER_SIZE,
    HOST_HOLD_TIMEOUT_MS,
    MAX_TELEMETRY_SAMPLES,
    TELEMETRY_HEADER_SIZE,
    TICK_PERIOD_S,
    UART_BITS_PER_BYTE,
    Mode,
)

SECONDS = 20.0
QUICK_SECONDS = 8.0
REPEATS = 2
BASELINE_SECONDS = 6.0
WARMUP_S = 3.0
RATE_HZ = 100
MS = 1000.0
GOAL_P99_MS = 150.0
GOAL_FPS = 15.0
DRAW_TARGET_FPS = 20.0
HOLD_CLEARS_S = HOST_HOLD_TIMEOUT_MS / 1000 + 0.5
"""The bridge serves one host at a time: a link that spoke holds it until silent this long."""
SPLIT = ("device_to_host", "host_to_frame", "frame_to_page", "page_to_draw")


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0..100)."""
    ordered = sorted(values)
    rank = max(0, min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1))))
    return ordered[rank]


def uart_boards(baud: int = DEFAULT_BAUD, rate_hz: int = RATE_HZ) -> int:
    """The most boards a UART at ``baud`` carries at ``rate_hz`` (telemetry frames of up to
    MAX_TELEMETRY_SAMPLES board-samples, each frame with its framing, header, tick and CRC)."""
    frame = COBS_OVERHEAD + 1 + HEADER_SIZE + TELEMETRY_HEADER_SIZE + CRC_SIZE  # + the delimiter
    n = 0
    while True:
        m = n + 1
        frames = math.ceil(m / MAX_TELEMETRY_SAMPLES)
        bits = (frames * frame + m * BOARD_SAMPLE_SIZE) * UART_BITS_PER_BYTE * rate_hz
        if bits > baud:
            return n
        n = m


async def set_in_motion(client: BoardClient, boards: list[int]) -> None:
    for i, board in enumerate(boards):
        await client.write(board, {"MODE": int(Mode.IDLE)})
        await client.write(board, {"CLEAR_FAULTS": 255})
        await client.write(board, {"WATCHDOG_MS": 0})
        await client.set_clamped(board, True)  # open loop drifts to an end stop; clamped, the force moves
        await client.write(board, {"EXC_KIND": 1, "SQUARE_PERIOD": 40 + 6 * (i % 8), "SQUARE_AMPLITUDE": 45,
                                   "SQUARE_OFFSET": 0})  # fmt: skip
        await client.write(board, {"MODE": int(Mode.EXCITATION)})


async def baseline(
    client: BoardClient, boards: list[int], seconds: float, tmp: Path, n: int
) -> dict[str, Any]:
    """The same boards streamed and recorded (run database first, then an empty record stream), no
    dashboard: CPU of this process, and the (tick, host receive time) of every sample."""
    path = tmp / f"baseline-{len(boards)}-{n}.db"
    store = RunStore.create(path)
    run_id = store.start_run("baseline", run_metadata(port="bench", boards={}), tick_s=client.tick_s)
    writer = SampleWriter(path, run_id, tick_s=client.tick_s)
    received: list[tuple[int, float]] = []
    stream = RecordStream()
    stream.subscribe(lambda record: received.append((getattr(record, "tick", -1), time.time())))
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
    received.clear()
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
    return {
        "cpu_pct_per_board": 100.0 * cpu / wall / len(boards),
        "received": [r for r in received if r[0] >= 0],
    }


async def page_clock_offset_ms(page: Any) -> float:
    """The page's clock minus this process's (ms), from a round trip (half of it is the uncertainty)."""
    best: tuple[float, float] | None = None
    for _ in range(5):
        t0 = time.time()
        at = await page.evaluate("performance.timeOrigin + performance.now()")
        t1 = time.time()
        if best is None or t1 - t0 < best[1]:
            best = (at - (t0 + t1) / 2 * MS, t1 - t0)
    assert best is not None
    return best[0]


def process_cpu_s(pid: int) -> float:
    """CPU seconds a process (every thread of it) has used so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def dashboard_window(
    link: Path, n_boards: int, seconds: float, browser: Any, tmp: Path, n: int
) -> dict[str, Any]:
    """One measured window of ``pneumo-bench dashboard --port LINK`` (its own process, as a user runs it):
    the page's stamps and frame rates, the dashboard process's CPU."""
    args = ["--port", str(link), "--db", str(tmp / f"dashboard-{n_boards}-{n}.db")]
    server = DashboardProcess(args, None, free_port(), token_file=tmp / "token")
    await asyncio.to_thread(server.start)
    assert server.process is not None
    try:
        rows = math.ceil(n_boards / 4)
        context = await browser.new_context(viewport={"width": 1700, "height": 150 + 330 * rows})
        page = await context.new_page()
        await page.goto(server.url)
        await page.wait_for_function(f"window.dashboard && window.dashboard.keys().length === {n_boards}",
                                     timeout=60_000)  # fmt: skip
        await asyncio.sleep(WARMUP_S)
        keys = await page.evaluate("window.dashboard.keys()")
        offset0 = await page_clock_offset_ms(page)
        await page.evaluate("window.dashboard.latency()")  # start the stamps afresh
        history0 = len(await page.evaluate("window.dashboard.fpsHistory()"))
        draws0, draw_ms0 = await page.evaluate("[window.dashboard.draws(), window.dashboard.drawMs()]")
        cpu0, wall0 = process_cpu_s(server.process.pid), time.monotonic()
        await asyncio.sleep(seconds)  # nothing asked of the page meanwhile
        cpu, wall = process_cpu_s(server.process.pid) - cpu0, time.monotonic() - wall0
        stamps = await page.evaluate("window.dashboard.latency()")
        fps = (await page.evaluate("window.dashboard.fpsHistory()"))[history0:]
        draws1, draw_ms1 = await page.evaluate("[window.dashboard.draws(), window.dashboard.drawMs()]")
        offset1 = await page_clock_offset_ms(page)
        tiles = await page.evaluate("window.dashboard.keys().map(k => window.dashboard.tile(k).stats)")
        await context.close()
    finally:
        await asyncio.to_thread(server.stop)
    await asyncio.sleep(HOLD_CLEARS_S)  # the bridge's hold on the dashboard's link clears
    return {
        "keys": keys,
        "stamps": stamps,
        "clock_offset_ms": (offset0 + offset1) / 2,
        "clock_drift_ms": offset1 - offset0,
        "fps": fps,
        "seconds": wall,
        "cpu_pct_per_board": 100.0 * cpu / wall / n_boards,
        "draws": draws1 - draws0,
        "draw_ms": draw_ms1 - draw_ms0,
        "lost": sum(t["lost"]["link"] + t["lost"]["dropped"] + t["lost"]["unrecorded"] for t in tiles),
    }


def latencies(window: dict[str, Any], ticks: dict[int, float]) -> dict[str, list[float]]:
    """Per drawn sample: tick-to-screen and its split (ms), on this process's clock."""
    s = window["stamps"]
    off = window["clock_offset_ms"]
    out: dict[str, list[float]] = {"tick_to_screen": [], **{k: [] for k in SPLIT}}
    for tick, rx, sent, recv, drawn in zip(s["tick"], s["rx"], s["sent"], s["recv"], s["draw"], strict=True):
        at = ticks.get(int(tick))
        if at is None:
            continue
        device = at * MS
        out["tick_to_screen"].append(drawn - off - device)
        out["device_to_host"].append(rx - device)
        out["host_to_frame"].append(sent - rx)
        out["frame_to_page"].append(recv - off - sent)
        out["page_to_draw"].append(drawn - recv)
    return out


async def measure(n_boards: int, seconds: float, repeats: int, browser: Any, tmp: Path) -> dict[str, Any]:
    stamps_path = tmp / f"ticks-{n_boards}.bin"
    link = tmp / f"pneumo-{n_boards}"
    extra = ("--link", str(link), "--tick-stamps", str(stamps_path))
    async with start_builtin_emulator(plant="nonlinear", boards=n_boards, seed=11, speed=1.0,
                                      extra_args=extra) as (url, handle):  # fmt: skip
        boards = list(handle.boards)
        windows, bases = [], []
        for n in range(repeats):  # alternate: baseline, dashboard, baseline, dashboard...
            async with await BoardClient.connect(url) as client:
                if n == 0:
                    await set_in_motion(client, boards)
                bases.append(await baseline(client, boards, BASELINE_SECONDS, tmp, n))
            await asyncio.sleep(HOLD_CLEARS_S)  # the bridge's hold on this link clears
            windows.append(await dashboard_window(link, n_boards, seconds, browser, tmp, n))
        await asyncio.sleep(1.2)  # the emulator writes its stamps once a second
        ticks = read_tick_stamps(stamps_path)
    per_window = [latencies(w, ticks) for w in windows]
    everything = {k: [v for w in per_window for v in w[k]] for k in per_window[0]}
    base_device = [(rx - ticks[t]) * MS for b in bases for t, rx in b["received"] if t in ticks]
    fps = [f for w in windows for f in w["fps"]]
    cpu = statistics.median(w["cpu_pct_per_board"] for w in windows)
    base_cpu = statistics.median(b["cpu_pct_per_board"] for b in bases)
    drawn = len(everything["tick_to_screen"])
    total_s = sum(w["seconds"] for w in windows)
    # the page's own span of draws (the calls that start and end a window reach a busy page late)
    drawn_s = sum(
        (max(w["stamps"]["draw"]) - min(w["stamps"]["draw"])) / MS for w in windows if w["stamps"]["draw"]
    )
    return {
        "boards": n_boards,
        "repeats": repeats,
        "seconds": round(total_s, 1),
        "samples_drawn": drawn,
        "samples_drawn_per_s_per_board": round(drawn / max(drawn_s, 1e-9) / n_boards, 1),
        "samples_unmatched": sum(len(w["stamps"]["tick"]) for w in windows) - drawn,
        "tick_to_screen_p50_ms": round(percentile(everything["tick_to_screen"], 50), 1),
        "tick_to_screen_p99_ms": round(percentile(everything["tick_to_screen"], 99), 1),
        "tick_to_screen_max_ms": round(max(everything["tick_to_screen"]), 1),
        "tick_to_screen_p99_ms_by_repeat": [
            round(percentile(w["tick_to_screen"], 99), 1) for w in per_window
        ],
        **{f"{k}_p50_ms": round(percentile(everything[k], 50), 2) for k in SPLIT},
        **{f"{k}_p99_ms": round(percentile(everything[k], 99), 2) for k in SPLIT},
        "baseline_device_to_host_p50_ms": round(percentile(base_device, 50), 2),
        "baseline_device_to_host_p99_ms": round(percentile(base_device, 99), 2),
        "page_fps": round(statistics.fmean(fps), 1),
        "page_fps_worst_second": round(min(fps), 1),
        "page_fps_by_repeat": [round(statistics.fmean(w["fps"]), 1) for w in windows],
        "page_ms_per_tile_draw": round(
            sum(w["draw_ms"] for w in windows) / max(1, sum(w["draws"] for w in windows)), 2
        ),
        "server_cpu_pct_per_board": round(cpu, 2),
        "baseline_cpu_pct_per_board": round(base_cpu, 2),
        "cpu_ratio_vs_baseline": round(cpu / max(base_cpu, 1e-6), 2),
        "lost_samples": sum(w["lost"] for w in windows),
        "stamps_dropped": sum(w["stamps"]["dropped"] for w in windows),
        "clock_drift_ms": round(max(abs(w["clock_drift_ms"]) for w in windows), 2),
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


def report(r: dict[str, Any], raf: float, uart: int) -> list[str]:
    """The human-readable lines of one board count, each figure beside its goal or baseline."""
    split = ", ".join(f"{k.replace('_', ' ')} {r[k + '_p50_ms']:.1f} / {r[k + '_p99_ms']:.1f}" for k in SPLIT)
    link = "within" if r["boards"] <= uart else "beyond"
    window_s = r["seconds"] / r["repeats"]
    fps_share = r["page_fps"] / DRAW_TARGET_FPS
    return [
        f"{r['boards']} boards at {RATE_HZ} Hz, {r['repeats']} x {window_s:.0f} s: the page drew "
        f"{r['samples_drawn']} samples ({r['samples_drawn_per_s_per_board']}/s per board), "
        f"{r['lost_samples']} lost",
        f"  tick-to-screen from the device tick: p50 {r['tick_to_screen_p50_ms']:.1f} ms, "
        f"p99 {r['tick_to_screen_p99_ms']:.1f} ms (goal < {GOAL_P99_MS:.0f}; by repeat "
        f"{r['tick_to_screen_p99_ms_by_repeat']}), max {r['tick_to_screen_max_ms']:.1f} ms",
        f"    of which, p50 / p99 ms: {split}",
        f"    baseline device tick -> host, no dashboard: p50 {r['baseline_device_to_host_p50_ms']:.2f} / "
        f"p99 {r['baseline_device_to_host_p99_ms']:.2f} ms",
        f"    link: an unpaced pty; a {DEFAULT_BAUD} baud UART carries at most {uart} boards at {RATE_HZ} Hz "
        f"({r['boards']} is {link} that)",
        f"  page: {r['page_fps']:.1f} fps per tile mean, worst second {r['page_fps_worst_second']:.1f} "
        f"(goal >= {GOAL_FPS:.0f} both); {fps_share:.2f} of the server's {DRAW_TARGET_FPS:.0f} frames/s, "
        f"bare rAF {raf:.0f}/s; {r['page_ms_per_tile_draw']:.2f} ms of script per tile draw",
        f"  server CPU {r['server_cpu_pct_per_board']:.2f} % of a core per board (the whole host process); "
        f"without the dashboard {r['baseline_cpu_pct_per_board']:.2f} %; "
        f"ratio {r['cpu_ratio_vs_baseline']:.2f}",
    ]


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_SECONDS:.0f} s windows, one repeat")
    parser.add_argument("--seconds", type=float, help=f"seconds per measured window (default {SECONDS:.0f})")
    parser.add_argument("--repeats", type=int, help=f"dashboard windows per board count (default {REPEATS})")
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
    repeats = args.repeats or (1 if args.quick else REPEATS)
    playwright_version, chromium_major = check_versions()
    from playwright.async_api import async_playwright

    load = os.getloadavg()
    results = []
    async with async_playwright() as pw:
        browser = await pw.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
        raf = await raf_rate(browser)
        with tempfile.TemporaryDirectory() as tmp:
            for n in counts:
                results.append(await measure(n, seconds, repeats, browser, Path(tmp)))
        version = browser.version
        await browser.close()
    load_after = os.getloadavg()
    uart = uart_boards()
    print(
        f"Chromium {version} (headless, Playwright {playwright_version}); bare rAF rate {raf:.0f}/s; "
        f"load average {load[0]:.2f} before, {load_after[0]:.2f} after, on {os.cpu_count()} CPUs"
    )
    for r in results:
        print("\n".join(report(r, raf, uart)))
    worst = {
        "boards": max(r["boards"] for r in results),
        "tick_to_screen_p50_ms": max(r["tick_to_screen_p50_ms"] for r in results),
        "tick_to_screen_p99_ms": max(r["tick_to_screen_p99_ms"] for r in results),
        "page_fps": min(r["page_fps"] for r in results),
        "page_fps_worst_second": min(r["page_fps_worst_second"] for r in results),
        "server_cpu_pct_per_board": max(r["server_cpu_pct_per_board"] for r in results),
        "baseline_cpu_pct_per_board": max(r["baseline_cpu_pct_per_board"] for r in results),
        "uart_115200_max_boards_at_100_hz": uart,
        "link": "unpaced pty",
        "load_average": [round(load[0], 2), round(load_after[0], 2)],
        "raf_fps": round(raf, 1),
        "chromium_major": chromium_major,
        "tick_s": TICK_PERIOD_S,
        "by_boards": {str(r["boards"]): r for r in results},
    }
    print(json.dumps(worst))


if __name__ == "__main__":
    asyncio.run(main())
