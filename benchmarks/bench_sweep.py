"""How fast sweeps run, against the machine's own parallel limit measured in the same run.

    python3 benchmarks/bench_sweep.py                 # 12 tasks, 3 repeats, every core (under 5 minutes)
    python3 benchmarks/bench_sweep.py --tasks 32 --repeats 5 --workers 2

Each task is the paper's position step (the built-in paper.toml, Table 1: 20 s of device time) on the
nonlinear plant with a random viscous friction, exactly as ``sweep run`` runs it, but without the valve
calibration paper.toml's experiment column makes before its first run (80-100 s of device time of open-loop
probes: it would be most of every task, and it is not what a sweep adds). Each repeat measures, interleaved
so that the load of a shared machine falls on all alike:

1. bare loops: one pure-Python CPU loop (about a second) in one warm process, then the same loop in N warm
   processes at once, before the sweeps and again after them (averaged): their speed-up N t_1 / t_N is what
   the machine grants N processes just now (on a shared 2-vCPU machine it moves between about 1.1 and 1.8);
2. the sweep on a local process pool of 1 worker and of N workers: device seconds per wall second. The
   pools are started once before the repeats (their processes import numpy, scipy and python-control:
   seconds each on a loaded machine) and that time is reported apart as ``pool_start_s``, as the cluster's
   below; the nominal run is not timed;
3. the same sweep on a local Dask cluster of N single-threaded workers (``dask scheduler`` and ``dask
   worker`` processes, started once before the repeats and the task modules imported in each: an existing
   cluster; ``dask_start_s``);
4. the bare campaign of the same task (``run_campaign`` in this process, no report; the median of three):
   the per-task overhead of a sweep is its wall time per task at 1 worker minus the bare campaign's.

The scaling efficiency is the sweep's speed-up (N workers over 1) divided by the bare loops' speed-up
(goal at least 0.8). Every figure is the median of the repeats. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import io
import json
import multiprocessing
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "bench" / "campaigns" / "paper.toml"
CALIBRATION_LINE = "calibrate_valves = true\n"
LOOP_TARGET_S = 1.0
"""Length of one bare loop on an idle core."""
DASK_START_TIMEOUT_S = 120.0
BARE_CAMPAIGNS = 3
"""Bare campaigns per repeat (their median is the repeat's)."""


def cpu_loop(iterations: int) -> float:
    """Pure-Python work, as the bench and the emulator do it (no numpy, no I/O); returns its wall time."""
    t0 = time.perf_counter()
    acc = 0
    for i in range(iterations):
        acc = (acc + i * i) % 1_000_003
    return time.perf_counter() - t0 if acc >= 0 else 0.0


def calibrate() -> int:
    n = 200_000
    return max(1, int(n * LOOP_TARGET_S / cpu_loop(n)))


def bare_loops(pool: Any, iterations: int, n: int) -> float:
    """Wall time of ``n`` loops run at once in the warm pool."""
    t0 = time.perf_counter()
    pool.map(cpu_loop, [iterations] * n, chunksize=1)
    return time.perf_counter() - t0


def base_campaign(folder: Path) -> Path:
    """paper.toml without its experiment column's valve calibration (see the module docstring)."""
    text = PAPER.read_text()
    if CALIBRATION_LINE not in text:
        raise SystemExit(f"{PAPER} no longer holds {CALIBRATION_LINE.strip()!r}: update the benchmark")
    path = folder / "paper-uncalibrated.toml"
    path.write_text(text.replace(CALIBRATION_LINE, ""))
    return path


def sweep_file(folder: Path, tasks: int) -> Path:
    text = f"""
[sweep]
name = "bench"
campaign = "{base_campaign(folder)}"
column = "experiment"
experiments = ["position_step"]
sampler = "random"
samples = {tasks}
seed = 3
batch_rows = {tasks}

[[parameter]]
name = "plant.friction.viscous_n_s_m"
distribution = "uniform"
low = 60.0
high = 120.0
"""
    path = folder / "bench.toml"
    path.write_text(text)
    return path


def fresh_copy(template: Path, folder: Path, name: str) -> Path:
    """A sweep directory with no rows yet (the template's nominal run reused)."""
    out = folder / name
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(template, out, ignore=shutil.ignore_patterns("rows", "traces"))
    return out


def timed_sweep(directory: Path, make_executor: Callable[[], Any]) -> dict[str, float]:
    from bench.sweep.layout import SweepDir
    from bench.sweep.runner import run_sweep
    from bench.sweep.store import read_rows

    t0 = time.perf_counter()
    outcome = run_sweep(SweepDir.open(directory), make_executor)
    wall_s = time.perf_counter() - t0
    rows = read_rows(directory).to_pylist()
    if outcome.statuses["completed"] != outcome.tasks:
        raise SystemExit(f"the benchmark sweep did not complete every task: {outcome.statuses}")
    return {
        "device_s": outcome.device_s,
        "wall_s": wall_s,
        "rate": outcome.device_s / wall_s,
        "task_wall_s": statistics.median(r["wall_s"] for r in rows),
    }


def bare_campaign(campaign_toml: str, folder: Path) -> float:
    """Wall time of the task's campaign run directly (``campaign run``'s code, no report)."""
    from bench.campaign.layout import ResultsDir
    from bench.campaign.loader import load_campaign
    from bench.campaign.progress import ConsoleProgress
    from bench.campaign.runner import run_campaign

    path = folder / "bare.toml"
    path.write_text(campaign_toml)
    spec = load_campaign(path)
    out = folder / "bare"
    if out.exists():
        shutil.rmtree(out)
    results = ResultsDir.create(out, spec, None)
    quiet = ConsoleProgress(1, 1.0, stream=io.StringIO())
    t0 = time.perf_counter()
    asyncio.run(run_campaign(spec, results, progress=quiet, report=False))
    return time.perf_counter() - t0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@contextlib.contextmanager
def local_dask(workers: int, folder: Path) -> Iterator[str]:
    """A Dask cluster of real processes: a scheduler and ``workers`` single-threaded workers."""
    import os

    from distributed import Client

    address = f"tcp://127.0.0.1:{free_port()}"
    host, port = address[len("tcp://") :].split(":")
    env = dict(
        os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH")) if p)
    )
    log = (folder / "dask.log").open("wb")
    procs = [
        subprocess.Popen(
            [sys.executable, "-m", "dask", "scheduler", "--host", host, "--port", port, "--no-dashboard"],
            cwd=REPO,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    ]
    procs.append(
        subprocess.Popen(
            [
                *(
                    sys.executable,
                    "-m",
                    "dask",
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    str(workers),
                ),
                *("--no-dashboard", "--memory-limit", "0", "--local-directory", str(folder / "dask-work")),
            ],
            cwd=REPO,
            env=env,
            stdout=log,
            stderr=subprocess.STDOUT,
        )
    )
    try:
        deadline = time.monotonic() + DASK_START_TIMEOUT_S
        while True:
            try:
                with Client(address, timeout=5) as client:
                    client.wait_for_workers(workers, timeout=max(1.0, deadline - time.monotonic()))
                break
            except (OSError, TimeoutError):
                if time.monotonic() > deadline:
                    raise SystemExit(f"the Dask cluster did not start; see {folder / 'dask.log'}") from None
                time.sleep(0.5)
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
            try:
                p.wait(10)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()


class Warm:
    """An executor kept open across repeats (a sweep closes its executor; these close at the end)."""

    def __init__(self, executor: Any) -> None:
        self.executor = executor

    def __getattr__(self, name: str) -> Any:
        return getattr(self.executor, name)

    def close(self) -> None: ...


def one_repeat(
    loops: Any,
    iterations: int,
    n: int,
    pools: tuple[Any, Any, Any],
    template: Path,
    folder: Path,
    task_campaign: str,
    tasks: int,
) -> dict[str, float]:
    """Every measurement once, interleaved (see the module docstring); the loops before and after the
    sweeps, averaged, so that they see the load the sweeps saw."""
    t1 = bare_loops(loops, iterations, 1)
    tn = bare_loops(loops, iterations, n)
    one = timed_sweep(fresh_copy(template, folder, "pool1"), lambda: Warm(pools[0]))
    bare = statistics.median(bare_campaign(task_campaign, folder) for _ in range(BARE_CAMPAIGNS))
    many = timed_sweep(fresh_copy(template, folder, "pooln"), lambda: Warm(pools[1]))
    dask = timed_sweep(fresh_copy(template, folder, "dask"), lambda: Warm(pools[2]))
    tn = (tn + bare_loops(loops, iterations, n)) / 2
    t1 = (t1 + bare_loops(loops, iterations, 1)) / 2
    return {
        "loop1": t1,
        "loopn": tn,
        "pool1": one["rate"],
        "pooln": many["rate"],
        "dask": dask["rate"],
        "bare": bare,
        "per_task_1": one["wall_s"] / tasks,
        "in_worker_1": one["task_wall_s"],
    }


def describe(r: dict[str, float], n: int) -> str:
    loops = f"loops 1 {r['loop1']:.2f} s, {n} {r['loopn']:.2f} s ({n * r['loop1'] / r['loopn']:.2f}x)"
    rates = f"pool 1 {r['pool1']:.1f}, pool {n} {r['pooln']:.1f}, Dask {n} {r['dask']:.1f}"
    task = f"a task at 1 worker {r['per_task_1']:.2f} s (in its worker {r['in_worker_1']:.2f} s)"
    return f"{loops}; device s per wall s: {rates}; bare campaign {r['bare']:.2f} s, {task}"


def main(argv: list[str] | None = None) -> int:
    from bench.sweep.executors import DaskCluster, LocalPool, default_workers
    from bench.sweep.runner import prepare
    from bench.sweep.spec import load_sweep
    from bench.sweep.tomlfile import dumps

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", type=int, default=12, help="tasks per sweep (default %(default)s)")
    parser.add_argument(
        "--repeats", type=int, default=3, help="repeats; figures are medians (default %(default)s)"
    )
    parser.add_argument("--workers", type=int, default=default_workers(), help="N (default: every core)")
    options = parser.parse_args(argv)
    n = options.workers
    log = sys.stderr
    runs: list[dict[str, float]] = []
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
        folder = Path(tmp)
        spec = load_sweep(sweep_file(folder, options.tasks))
        template = prepare(spec, folder / "template").root
        task_campaign = dumps(spec.task_campaign(0))
        print(f"{options.tasks} tasks of {spec.task_device_s():.1f} s device time, N = {n}", file=log)
        iterations = calibrate()
        t0 = time.perf_counter()
        with local_dask(n, folder) as address:
            pools = (LocalPool(1), LocalPool(n), DaskCluster(address))
            dask_start_s = time.perf_counter() - t0 + pools[2].start()
            print(f"Dask cluster of {n} workers at {address} started in {dask_start_s:.1f} s", file=log)
            pool_start = (pools[0].start(), pools[1].start())
            print(
                f"pools of 1 and {n} workers started in {pool_start[0]:.1f} / {pool_start[1]:.1f} s", file=log
            )
            try:
                with multiprocessing.get_context("spawn").Pool(n) as loops:
                    loops.map(cpu_loop, [1000] * n)  # the processes exist before the first timing
                    for r in range(options.repeats):
                        args = (loops, iterations, n, pools, template, folder, task_campaign)
                        runs.append(one_repeat(*args, options.tasks))
                        print(f"repeat {r + 1}: {describe(runs[-1], n)}", file=log)
            finally:
                for pool in pools:
                    pool.close()
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    loop_speedup = n * med["loop1"] / med["loopn"]
    sweep_speedup = med["pooln"] / med["pool1"]
    dask_speedup = med["dask"] / med["pool1"]
    summary = {
        "tasks": options.tasks,
        "workers": n,
        "repeats": options.repeats,
        "task_device_s": spec.task_device_s(),
        "device_s_per_wall_s_1": med["pool1"],
        "device_s_per_wall_s_n": med["pooln"],
        "sweep_speedup_n": sweep_speedup,
        "bare_loop_speedup_n": loop_speedup,
        "scaling_efficiency": sweep_speedup / loop_speedup,
        "dask_device_s_per_wall_s_n": med["dask"],
        "dask_scaling_efficiency": dask_speedup / loop_speedup,
        "dask_start_s": dask_start_s,
        "pool_start_s_1": pool_start[0],
        "pool_start_s_n": pool_start[1],
        "bare_campaign_wall_s": med["bare"],
        "sweep_wall_per_task_s_1": med["per_task_1"],
        "task_overhead_s": med["per_task_1"] - med["bare"],
        "runs": runs,
    }
    efficiency = f"{summary['scaling_efficiency']:.2f} (Dask {summary['dask_scaling_efficiency']:.2f})"
    print(
        f"\nspeed-up with {n} workers: sweep {sweep_speedup:.2f}x (Dask {dask_speedup:.2f}x), bare loops "
        f"{loop_speedup:.2f}x: scaling efficiency {efficiency}, goal >= 0.8. A task at 1 worker "
        f"{med['per_task_1']:.2f} s, the bare campaign {med['bare']:.2f} s: "
        f"{summary['task_overhead_s']:.2f} s overhead per task",
        file=log,
    )
    print(json.dumps(summary, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
