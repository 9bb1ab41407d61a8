"""The screenshots of docs/dashboard.md, taken as a user sees the page (headless Chromium, Playwright).

    python scripts/dashboard_screenshots.py [--out docs/figures]

1. ``dashboard-live.png``: four emulated boards at 100 Hz - two in square-wave excitation with their rods
   clamped (the force follows the valves), one in position mode and one in compliance, both stepped through
   the page's own commands (``--enable-commands 0x12,0x13``) - on ``pneumo-bench dashboard --port LINK``.
2. ``dashboard-campaign.png``: the campaign panel of ``campaign run FILE --dashboard`` at its end: the
   scorecard, the report's links, every run's verdict and figures, the log.
3. ``dashboard-runs.png``: that campaign's position step, simulation against experiment, in the runs
   viewer, aligned at the step.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(REPO), str(REPO / "tests" / "dashboard")]

from dashboard_browser import DashboardProcess, EmulatorProcess, free_port, launched  # noqa: E402

from bench.client import BoardClient  # noqa: E402
from protocol.constants import Mode  # noqa: E402

CAMPAIGN = """
[campaign]
name = "screenshot"
description = "A position step and a force step on both columns, for the dashboard's screenshots"
seed = 2
[columns.simulation]
plant = "linear"
registers = { PWM_DEADZONE = 0, FORCE_LIMIT = 0 }
[columns.experiment]
plant = "nonlinear"
calibrate_valves = true
registers = { POSITION_DEADBAND = 0.05, FORCE_PWM_DITHER = 1 }
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "position_step"
kind = "position_step"
start_mm = 100.0
target_mm = 150.0
pre_s = 1.0
duration_s = 6.0
[[experiment]]
name = "force_step"
kind = "force_step"
clamp_mm = 30.0
target_n = 60.0
pre_s = 1.0
duration_s = 6.0
"""


async def prepare(pty: str, boards: list[int]) -> None:
    async with await BoardClient.connect(pty) as client:
        for i, board in enumerate(boards):
            await client.write(board, {"MODE": int(Mode.IDLE)})
            await client.write(board, {"CLEAR_FAULTS": 255, "WATCHDOG_MS": 0})
            if i < 2:
                await client.set_clamped(board, True)
                square = {"SQUARE_PERIOD": 60 + 40 * i, "SQUARE_AMPLITUDE": 50 + 20 * i, "SQUARE_OFFSET": 0}
                await client.write(board, {"EXC_KIND": 1, **square})
                await client.write(board, {"MODE": int(Mode.EXCITATION)})


def in_thread(coroutine: object) -> None:
    """Playwright's sync API holds this thread's event loop: the coroutine runs in a thread of its own."""
    errors: list[BaseException] = []

    def target() -> None:
        try:
            asyncio.run(coroutine)  # type: ignore[arg-type]
        except BaseException as exc:
            errors.append(exc)

    thread = threading.Thread(target=target)
    thread.start()
    thread.join()
    if errors:
        raise errors[0]


def live(out: Path, browser: object, folder: Path) -> None:
    emu = EmulatorProcess(folder / "pneumo0", 4).start()
    try:
        in_thread(prepare(emu.info["pty"], emu.addresses))
        server = DashboardProcess(
            ["--port", str(emu.link), "--enable-commands", "0x12,0x13"], None, free_port(), folder / "token"
        ).start()
        try:
            context = browser.new_context(viewport={"width": 1160, "height": 900})  # type: ignore[attr-defined]
            page = context.new_page()
            page.goto(server.url)
            page.wait_for_function("window.dashboard && window.dashboard.keys().length === 4", timeout=60_000)
            page.evaluate("dashboard.command('0x12', 'setpoint', {position_mm: 100})")
            page.evaluate("dashboard.command('0x12', 'mode', {mode: 'position'})")
            page.evaluate("dashboard.command('0x13', 'ks', {ks_n_per_mm: 0.8})")
            page.evaluate("dashboard.command('0x13', 'setpoint', {position_mm: 100})")
            page.evaluate("dashboard.command('0x13', 'mode', {mode: 'compliance'})")
            for target in (140, 70, 120, 90, 130, 100):
                time.sleep(4)
                page.evaluate(f"dashboard.command('0x12', 'setpoint', {{position_mm: {target}}})")
                page.evaluate(f"dashboard.command('0x13', 'setpoint', {{position_mm: {200 - target}}})")
            time.sleep(3)
            page.screenshot(path=str(out / "dashboard-live.png"), full_page=True)
            context.close()
        finally:
            server.stop()
    finally:
        emu.stop()


def campaign(out: Path, browser: object, folder: Path) -> None:
    (folder / "screenshot.toml").write_text(CAMPAIGN)
    results = folder / "results"
    env = {**os.environ, "PYTHONPATH": str(REPO), "XDG_CONFIG_HOME": str(folder / "config")}
    argv = [sys.executable, "-m", "bench", "campaign", "run", "screenshot.toml", "--out", str(results),
            "--dashboard", f"127.0.0.1:{free_port()}", "--dashboard-linger", "300"]  # fmt: skip
    process = subprocess.Popen(
        argv, cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        assert process.stderr is not None
        url = ""
        while not url:
            line = process.stderr.readline()
            if not line:
                raise RuntimeError(f"the campaign stopped (exit {process.poll()})")
            if line.startswith("dashboard: http://"):
                url = line.split(" ", 1)[1].strip()
        context = browser.new_context(viewport={"width": 1500, "height": 1300})  # type: ignore[attr-defined]
        page = context.new_page()
        page.goto(url)
        page.wait_for_function("dashboard.campaign() !== null", timeout=60_000)
        page.click("#show-campaign")
        page.wait_for_function("dashboard.campaign().result !== null", timeout=600_000)
        page.wait_for_timeout(500)
        page.screenshot(path=str(out / "dashboard-campaign.png"), full_page=True)
        page.set_viewport_size({"width": 1500, "height": 1000})
        page.click("#show-runs")
        page.wait_for_function("dashboard.runs.rows().length >= 4", timeout=30_000)
        rows = page.evaluate("dashboard.runs.rows()")
        wanted = [i for i, r in enumerate(rows) if "position_step" in r["label"]]
        page.select_option("#runs-align", "step")
        page.evaluate(f"dashboard.runs.choose({wanted})")
        page.evaluate("dashboard.runs.setRange(-1, 4)")
        page.wait_for_timeout(500)
        page.screenshot(path=str(out / "dashboard-runs.png"), full_page=True)
        context.close()
    finally:
        process.send_signal(signal.SIGINT)
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "figures")
    parser.add_argument("--only", choices=("live", "campaign"), help="take only these screenshots")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp, launched() as browser:
        if args.only in (None, "live"):
            live(args.out, browser, Path(tmp))
        if args.only in (None, "campaign"):
            campaign(args.out, browser, Path(tmp))
    print(f"screenshots in {args.out}")


if __name__ == "__main__":
    main()
