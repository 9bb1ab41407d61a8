"""A real local Dask cluster for the tests that hand work to one (tests/sweep, tests/plant's fit): a
``dask scheduler`` and ``dask worker`` processes started with the ``dask`` command line on a free port, this
checkout on their path. tests/conftest.py starts one per session: each start costs seconds of two loaded
cores, and the tests need a cluster of real processes, not one of their own."""

from __future__ import annotations

import contextlib
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from helpers.processes import ENV, ROOT

START_TIMEOUT_S = 90.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


def _start(argv: list[str], log: Path) -> subprocess.Popen[bytes]:
    with log.open("wb") as out:
        return subprocess.Popen(argv, cwd=ROOT, env=ENV, stdout=out, stderr=subprocess.STDOUT)


@contextlib.contextmanager
def dask_cluster(logs: Path, workers: int) -> Iterator[str]:
    """The address of a scheduler with ``workers`` single-threaded worker processes, their logs in
    ``logs``; all stopped on exit."""
    from distributed import Client

    address = f"tcp://127.0.0.1:{free_port()}"
    host, port = address[len("tcp://") :].split(":")
    dask = [sys.executable, "-m", "dask"]
    started: list[subprocess.Popen[bytes]] = []
    try:
        scheduler = [*dask, "scheduler", "--host", host, "--port", port, "--no-dashboard"]
        worker = [*dask, "worker", address, "--nthreads", "1", "--nworkers", str(workers), "--no-dashboard"]
        worker += ["--memory-limit", "0", "--local-directory", str(logs / "work")]
        started.append(_start(scheduler, logs / "scheduler.log"))
        started.append(_start(worker, logs / "workers.log"))
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(workers, timeout=max(1.0, deadline - time.monotonic()))
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline or any(p.poll() is not None for p in started):
                    text = "".join(f.read_text(errors="replace")[-3000:] for f in logs.glob("*.log"))
                    raise RuntimeError(f"the Dask cluster did not start:\n{text}") from None
                time.sleep(0.5)
        yield address
    finally:
        for process in reversed(started):
            with contextlib.suppress(Exception):
                _stop(process)
