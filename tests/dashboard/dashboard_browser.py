"""A real headless Chromium for the dashboard's browser tests and benchmark: Debian's, driven by Playwright.

Playwright cannot download its own browser here, so it is pointed at ``/usr/bin/chromium`` (``.ci/run``
installs it). Playwright is pinned (pyproject's test extra) to the release whose driver was built for that
Chromium's major version; :func:`check_versions` says at once, by name and number, when either moved.
"""

from __future__ import annotations

import contextlib
import http.server
import json
import re
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[2]
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
SERVER_START_S = 60.0


def pinned_playwright() -> str:
    """The Playwright release pyproject's test extra pins."""
    text = (REPO / "pyproject.toml").read_text()
    found = re.search(r'"playwright==([0-9.]+)"', text)
    if found is None:
        raise AssertionError("pyproject.toml's test extra must pin playwright==X.Y.Z")
    return found.group(1)


def driver_chromium_major() -> int:
    """The Chromium major version the installed Playwright driver was built for."""
    import playwright

    browsers = Path(playwright.__file__).parent / "driver" / "package" / "browsers.json"
    for browser in json.loads(browsers.read_text())["browsers"]:
        if browser["name"] == "chromium":
            return int(browser["browserVersion"].split(".")[0])
    raise AssertionError(f"{browsers} names no chromium")


def chromium_major() -> int:
    if shutil.which(CHROMIUM) is None:
        raise AssertionError(f"{CHROMIUM} is missing: apt-get install chromium (.ci/run does)")
    out = subprocess.run([CHROMIUM, "--version"], capture_output=True, text=True, check=True).stdout
    found = re.search(r"Chromium (\d+)\.", out)
    if found is None:
        raise AssertionError(f"cannot read the Chromium version from {out!r}")
    return int(found.group(1))


def check_versions() -> tuple[str, int]:
    """Fail, saying what to change, unless the installed Playwright is the pinned one and its driver was
    built for the installed Chromium's major version."""
    installed = metadata.version("playwright")
    pinned = pinned_playwright()
    if installed != pinned:
        raise AssertionError(
            f"playwright {installed} is installed, pyproject pins {pinned}: pip install '.[test]'"
        )
    wanted, have = driver_chromium_major(), chromium_major()
    if wanted != have:
        raise AssertionError(
            f"playwright {pinned}'s driver is built for Chromium {wanted}, the system has Chromium {have}: "
            "pin the playwright release whose driver/package/browsers.json names that Chromium major"
        )
    return pinned, have


@contextlib.contextmanager
def launched() -> Iterator[Any]:
    """A started Playwright and a headless Chromium with a fresh profile; yields the browser."""
    from playwright.sync_api import sync_playwright

    check_versions()
    with sync_playwright() as pw:
        # Playwright starts every launch on a new empty profile of its own (a fresh --user-data-dir).
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=list(CHROMIUM_ARGS), headless=True)
        try:
            major = int(browser.version.split(".")[0])
            if major != chromium_major():
                raise AssertionError(f"launched Chromium {browser.version}, expected {CHROMIUM}'s")
            yield browser
        finally:
            browser.close()


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


class EmulatorProcess:
    """A built-in emulator as its own process on a stable ``--link`` symlink, which a test may kill (SIGKILL,
    as a crash or an unplugged adapter would end it) and start again on the same link."""

    def __init__(self, link: Path, boards: int, seed: int = 3) -> None:
        self.link = link
        self.boards = boards
        self.seed = seed
        self.process: subprocess.Popen[str] | None = None
        self.info: dict[str, Any] = {}

    def start(self) -> EmulatorProcess:
        from bench.launcher import emulator_argv, emulator_env

        argv = emulator_argv(plant="nonlinear", boards=self.boards, seed=self.seed, speed=1.0,
                             extra_args=("--link", str(self.link)))  # fmt: skip
        self.process = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=emulator_env()
        )
        assert self.process.stdout is not None
        line = self.process.stdout.readline()
        if not line:
            raise RuntimeError(
                f"the emulator exited with {self.process.wait()} before printing its endpoints"
            )
        self.info = json.loads(line)
        return self

    @property
    def addresses(self) -> list[int]:
        return [int(b, 0) if isinstance(b, str) else int(b) for b in self.info["boards"]]

    def kill(self) -> None:
        process, self.process = self.process, None
        if process is not None:
            process.kill()
            process.wait()

    def stop(self) -> None:
        process, self.process = self.process, None
        if process is None:
            return
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


class DashboardProcess:
    """``pneumo-bench dashboard`` as its own process (stopped with SIGTERM, as Ctrl-C would). Its token lives
    in ``token_file`` (the dashboard creates it, mode 0600, and reuses it when started again); or, given
    ``token``, in the environment."""

    def __init__(self, args: list[str], token: str | None, port: int, token_file: Path | None = None) -> None:
        self.args = args
        self.token = token
        self.port = port
        self.token_file = token_file
        self.process: subprocess.Popen[str] | None = None
        self.url = ""

    def start(self) -> DashboardProcess:
        env = {**_environ(), "PYTHONPATH": str(REPO)}
        env.pop("PNEUMO_DASHBOARD_TOKEN", None)
        if self.token is not None:
            env["PNEUMO_DASHBOARD_TOKEN"] = self.token
        extra = ["--token-file", str(self.token_file)] if self.token_file is not None else []
        argv = [
            sys.executable,
            "-m",
            "bench",
            "dashboard",
            "--http",
            f"127.0.0.1:{self.port}",
            *extra,
            *self.args,
        ]
        self.process = subprocess.Popen(
            argv, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        assert self.process.stdout is not None
        deadline = time.monotonic() + SERVER_START_S
        line = ""
        while time.monotonic() < deadline:
            line = self.process.stdout.readline()
            if line.startswith("http://") or not line:
                break
        if not line.startswith("http://"):
            code = self.process.poll()
            err = self.process.stderr.read() if self.process.stderr and code is not None else ""
            raise RuntimeError(f"the dashboard did not start (exit code {code}): {err}")
        self.url = line.strip()
        return self

    def stop(self) -> int:
        process, self.process = self.process, None
        if process is None:
            return 0
        process.send_signal(signal.SIGTERM)
        try:
            return process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            process.kill()
            return process.wait()


def _environ() -> dict[str, str]:
    import os

    return dict(os.environ)


@contextlib.contextmanager
def foreign_site() -> Iterator[str]:
    """Another web page on this machine (another port: another origin); yields its URL."""

    class Page(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            body = b"<!doctype html><title>another site</title><p>hello"
            self.send_response(200)
            self.send_header("content-type", "text/html")
            self.send_header("content-length", str(len(body)))
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: Any) -> None:
            return None

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Page)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/"
    finally:
        server.shutdown()
        server.server_close()
