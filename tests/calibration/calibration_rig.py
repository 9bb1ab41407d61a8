"""What the end-to-end calibration tests share: an emulator on a pty started the way the launcher starts
it, the command run as a user runs it, and a client that reads the board behind the command's back."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from bench.client import BoardClient
from bench.launcher import emulator_argv, emulator_env

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
BOARD = 0x10


@contextmanager
def running_emulator(plant_params: Path | None = None) -> Iterator[str]:
    """Yield the pty of a lockstep emulator (the default nonlinear plant, or ``plant_params``)."""
    extra = ("--plant-params", str(plant_params)) if plant_params else ()
    argv = emulator_argv(plant="nonlinear", boards=1, seed=1, speed="max", extra_args=extra)
    process = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=emulator_env()
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        if not line:
            raise RuntimeError(f"emulator exited with {process.wait()} before printing its endpoints")
        yield str(json.loads(line)["pty"])
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def calibrate(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess[str]:
    """``pneumo-bench calibrate ARGS`` in a subprocess."""
    return subprocess.run(
        [sys.executable, "-m", "bench.cli", "calibrate", *args],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=timeout,
        check=False,
        cwd=ROOT,
    )


def start_calibrate(*args: str) -> subprocess.Popen[str]:
    """``pneumo-bench calibrate ARGS`` running in the background (its stderr a pipe, for the progress)."""
    return subprocess.Popen(
        [sys.executable, "-m", "bench.cli", "calibrate", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=ENV,
        cwd=ROOT,
    )


async def _read(port: str, names: Iterable[str], writes: Mapping[str, float] | None) -> dict[str, Any]:
    async with await BoardClient.connect(port) as client:
        if writes:
            await client.write(BOARD, dict(writes))
        values = await client.read(BOARD, list(names))
        values["TICK"] = await client.device_tick()
        return values


def board(port: str, names: Iterable[str], writes: Mapping[str, float] | None = None) -> dict[str, Any]:
    """Write ``writes`` (if any), then read ``names`` and the bridge's TICK (in lockstep it only moves when
    someone runs the device)."""
    return asyncio.run(_read(port, names, writes))


def strict_json(text: str) -> Any:
    """Parse JSON, refusing NaN and infinities (strict JSON has none)."""

    def refuse(value: str) -> Any:
        raise AssertionError(f"not strict JSON: {value}")

    return json.loads(text, parse_constant=refuse)
