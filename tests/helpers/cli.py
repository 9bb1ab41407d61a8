"""The commands as a user runs them (tests/cli; its conftest.py makes the fixtures): subprocesses of
``python -m bench`` and ``python -m emulator`` from this checkout, an emulator of the test's own on a pty
link, and an announcement folder of the test's own (so that ``ports`` sees only the emulators the test
started)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 60.0
STOP_TIMEOUT_S = 20.0


def cli_env(runtime_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    env["PNEUMO_HIL_RUNTIME_DIR"] = str(runtime_dir)
    env["MPLBACKEND"] = "Agg"
    return env


@dataclass
class Cli:
    """Runs the two programs with this checkout and the test's announcement folder."""

    env: dict[str, str]
    cwd: Path

    def argv(self, program: str, args: tuple[str, ...]) -> list[str]:
        return [sys.executable, "-m", program, *args]

    def bench(self, *args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
        return self.run("bench", *args, timeout=timeout)

    def run(self, program: str, *args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
        return subprocess.run(
            self.argv(program, args),
            capture_output=True,
            text=True,
            env=self.env,
            cwd=self.cwd,
            timeout=timeout,
            check=False,
        )

    def start(self, program: str, *args: str) -> subprocess.Popen[str]:
        return subprocess.Popen(
            self.argv(program, args),
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=self.env,
            cwd=self.cwd,
        )

    def interrupt(self, process: subprocess.Popen[str], timeout: float = STOP_TIMEOUT_S) -> tuple[str, str]:
        """SIGINT, then the process's output once it ended (killed and failed after ``timeout``)."""
        process.send_signal(signal.SIGINT)
        try:
            return process.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            _, err = process.communicate()
            pytest.fail(f"did not stop within {timeout} s of SIGINT:\n{err[-2000:]}")


@dataclass
class RunningEmulator:
    """A ``python -m emulator`` of the test's own: its JSON line, its process, its link."""

    info: dict[str, Any]
    process: subprocess.Popen[str]

    @property
    def port(self) -> str:
        return str(self.info["link"] or self.info["pty"])


def start_emulator(cli: Cli, *args: str) -> RunningEmulator:
    process = cli.start("emulator", "--json", *args)
    assert process.stdout is not None
    deadline = time.monotonic() + START_TIMEOUT_S
    line = process.stdout.readline()
    if not line or time.monotonic() > deadline:
        process.kill()
        pytest.fail(f"emulator did not start: {process.communicate()[1][-2000:]}")
    return RunningEmulator(json.loads(line), process)


def stop_emulator(cli: Cli, emulator: RunningEmulator) -> int:
    if emulator.process.poll() is None:
        cli.interrupt(emulator.process)
    return int(emulator.process.returncode)


def json_lines(text: str) -> list[dict[str, Any]]:
    """Every line of ``text`` as strict JSON (NaN and infinities refused)."""

    def refuse(constant: str) -> None:
        raise ValueError(f"not strict JSON: {constant}")

    return [json.loads(line, parse_constant=refuse) for line in text.splitlines() if line.strip()]
