"""Real processes for end-to-end tests: an emulator started the way the launcher starts it, and the bench's
command line run as a user runs it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from bench.launcher import emulator_argv, emulator_env

ROOT = Path(__file__).resolve().parents[2]
"""The checkout the tests run from."""

ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p)}
"""The environment of a subprocess that must import this checkout, not an installed copy."""

START_TIMEOUT_S = 60.0


@contextmanager
def emulator_process(extra_args: Sequence[str] = (), **options: Any) -> Iterator[dict[str, Any]]:
    """A lockstep emulator subprocess (the launcher's argv; ``options`` override plant, boards, seed, speed);
    yields its JSON line (``info["url"]`` is the port). SIGTERM afterwards."""
    settings = {"plant": "nonlinear", "boards": 1, "seed": 1, "speed": "max", **options}
    argv = emulator_argv(**settings, extra_args=tuple(extra_args))
    process = subprocess.Popen(
        argv, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=emulator_env()
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        if not line:
            raise RuntimeError(f"emulator exited with {process.wait()} before printing its endpoints")
        yield json.loads(line)
    finally:
        process.send_signal(signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def bench_argv(*args: str) -> list[str]:
    """``pneumo-bench ARGS`` as a subprocess argv on this checkout."""
    return [sys.executable, "-m", "bench", *args]
