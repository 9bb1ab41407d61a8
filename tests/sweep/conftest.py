"""The sweep tests' real local Dask cluster: ``dask scheduler`` and ``dask worker`` processes, free ports."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import time
from collections.abc import Iterator

import pytest
from sweep_helpers import REPO, child_env, free_port

DASK_WORKERS = 2
DASK_START_TIMEOUT_S = 90.0


def _stop(process: subprocess.Popen[bytes]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


@pytest.fixture(scope="session")
def dask_scheduler(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """The address of a Dask cluster of real processes: a scheduler and DASK_WORKERS single-threaded workers
    started with the ``dask`` command line, stopped after the session."""
    from distributed import Client

    logs = tmp_path_factory.mktemp("dask")
    address = f"tcp://127.0.0.1:{free_port()}"
    host, port = address[len("tcp://") :].split(":")
    env = child_env()
    started: list[subprocess.Popen[bytes]] = []
    try:
        with (logs / "scheduler.log").open("wb") as log:
            started.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "dask",
                        "scheduler",
                        "--host",
                        host,
                        "--port",
                        port,
                        "--no-dashboard",
                    ],
                    cwd=REPO,
                    env=env,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
        with (logs / "workers.log").open("wb") as log:
            started.append(
                subprocess.Popen(
                    [
                        sys.executable,
                        "-m",
                        "dask",
                        "worker",
                        address,
                        "--nthreads",
                        "1",
                        "--nworkers",
                        str(DASK_WORKERS),
                        "--no-dashboard",
                        "--memory-limit",
                        "0",
                        "--local-directory",
                        str(logs / "work"),
                    ],
                    cwd=REPO,
                    env=env,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                )
            )
        deadline = time.monotonic() + DASK_START_TIMEOUT_S
        while True:
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(DASK_WORKERS, timeout=max(1.0, deadline - time.monotonic()))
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
