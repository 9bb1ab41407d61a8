"""What the dashboard tests share: synthetic samples, a hub's app behind Starlette's test client."""

from __future__ import annotations

import contextlib
import json
import signal
import subprocess
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from starlette.testclient import TestClient

from bench.dashboard.app import DashboardApp
from bench.dashboard.commands import DashboardCommands
from bench.dashboard.hub import DashboardHub
from bench.dashboard.security import Guard, HttpAddress
from bench.launcher import emulator_argv, emulator_env
from bench.records import Gap, TelemetrySample

TOKEN = "test-token-0123456789abcdef"
ORIGIN = "http://127.0.0.1:8050"
ADDRESS = HttpAddress("127.0.0.1", 8050)
REPO = Path(__file__).resolve().parents[2]


def sample(tick: int, board: int = 0x10, *, gap: Gap | None = None, mode: int = 2) -> TelemetrySample:
    """A sample whose values follow its tick, so a bucket's min and max are known."""
    return TelemetrySample(board, tick, 100.0 + (tick % 50) * 0.1, 10.0 - (tick % 7), (tick % 11) - 5, 120.0,
                           mode, 1, 0, tick % 256, gap)  # fmt: skip


def feed(hub: DashboardHub, ticks: Iterable[int], key: str = "0x10", rx_s: float = 1000.0) -> None:
    for tick in ticks:
        hub.add_sample(key, sample(tick, int(key.rsplit("/", 1)[-1], 16)), rx_s)


def make_app(
    hub: DashboardHub, commands: DashboardCommands | None = None, runs: str | None = None
) -> DashboardApp:
    return DashboardApp(hub, Guard(TOKEN, ADDRESS), commands=commands, runs_path=runs)


def client(app: DashboardApp) -> TestClient:
    return TestClient(app.app, base_url="http://127.0.0.1:8050")


def hello(
    tab: str = "tab1",
    epoch: str | None = None,
    cursors: dict[str, dict[str, int]] | None = None,
    window_s: float = 30.0,
    width_px: int = 300,
) -> str:
    return json.dumps({"type": "hello", "tab": tab, "epoch": epoch, "cursors": cursors or {},
                       "view": {"window_s": window_s, "width_px": width_px}})  # fmt: skip


def ws_url() -> str:
    return f"/ws?token={TOKEN}"


def frames_until(ws: Any, predicate: Any, limit: int = 100) -> list[dict[str, Any]]:
    """Messages received until one satisfies ``predicate`` (that one included)."""
    seen = []
    for _ in range(limit):
        message = ws.receive_json()
        seen.append(message)
        if predicate(message):
            return seen
    raise AssertionError(f"no matching message in {limit}: last {seen[-1]}")


def buckets_of(messages: Iterable[dict[str, Any]], key: str = "0x10") -> dict[int, list[float]]:
    """Every bucket the messages carried for ``key`` (frames and fills), by index."""
    out: dict[int, list[float]] = {}
    for message in messages:
        if message["type"] == "frame" and key in message["boards"]:
            for row in message["boards"][key].get("buckets", []):
                out[row[0]] = row
        elif message["type"] == "fill" and message["key"] == key:
            for row in message["buckets"]:
                out[row[0]] = row
    return out


@contextlib.contextmanager
def emulator(boards: int = 1, speed: str = "1") -> Iterator[dict[str, Any]]:
    """A built-in emulator on a pty, as its own process; yields its JSON line."""
    argv = emulator_argv(
        plant="nonlinear", boards=boards, seed=3, speed=speed if speed == "max" else float(speed)
    )
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                               env=emulator_env())  # fmt: skip
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        if not line:
            raise RuntimeError(f"the emulator exited with {process.wait()} before printing its endpoints")
        yield json.loads(line)
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
