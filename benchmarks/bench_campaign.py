"""Wall time of the paper campaign against its device time, and the bench's per-sample overhead.

    python benchmarks/bench_campaign.py            # all of the paper campaign (about 350 s device time)
    python benchmarks/bench_campaign.py --quick    # its first three experiments

1. The campaign runs on the built-in emulator (lockstep, as fast as possible) exactly as ``pneumo-bench
   campaign run`` does it, into a temporary results directory. Baseline: its device time (real time on
   hardware); the ratio is the speed-up (target >= 20x). ``wall_s`` is the campaign's runs, emulator starts
   included; the report (figures, summary) is timed apart as ``report_s``.
2. Per-sample overhead: the same device time of position hold streamed by a bare client in the same run
   (plain pyserial and the protocol codec: grant credit, decode telemetry, nothing else) against the
   bench's executor on that plan (client, fan-out, executor, SQLite writer). The difference per sample
   is the bench's overhead; the bench process's CPU time per sample is printed too.

Last line: one JSON object with ``device_s``, ``wall_s``, ``speedup`` and the rest.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tempfile
import time
from pathlib import Path

import serial

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from bench.campaign.layout import ResultsDir  # noqa: E402
from bench.campaign.loader import load_campaign  # noqa: E402
from bench.campaign.runner import report_inputs, run_campaign  # noqa: E402
from bench.client import BoardClient  # noqa: E402
from bench.experiments.executor import LOCKSTEP_CHUNK_TICKS, LOCKSTEP_LOOKAHEAD_TICKS, PlanExecutor  # noqa: E402
from bench.experiments.hands import EmulatorHands  # noqa: E402
from bench.experiments.kinds import KINDS  # noqa: E402
from bench.experiments.params import check_params  # noqa: E402
from bench.launcher import launch_emulator  # noqa: E402
from bench.report.build import build_report  # noqa: E402
from protocol.codec import Decoder, encode  # noqa: E402
from protocol.constants import BRIDGE_ADDRESS, DEFAULT_ACTUATOR_ADDRESS, DeviceKind, Mode  # noqa: E402
from protocol.messages import StreamConfig, Telemetry, WriteRequest  # noqa: E402
from protocol.registers import by_name  # noqa: E402
from protocol.values import to_raw  # noqa: E402

PAPER = REPO / "bench" / "campaigns" / "paper.toml"
QUICK_EXPERIMENTS = 3
OVERHEAD_DEVICE_S = 20.0
"""Device time of the per-sample overhead comparison (2000 samples at 100 Hz)."""


class QuietProgress:
    """Progress sink that prints one line per run (the benchmark's log)."""

    def __init__(self) -> None:
        self.runs = 0

    def skipped(self, key: str, device_s: float) -> None: ...

    def run_started(self, key: str, device_s: float) -> None: ...

    def ticks(self, done: int, total: int) -> None: ...

    def run_finished(self, key: str, status: str, samples: int, lost: int, wall_s: float) -> None:
        self.runs += 1
        print(f"  {key}: {status}, {samples} samples, {lost} lost, {wall_s:.2f} s", file=sys.stderr)

    def message(self, text: str) -> None:
        print(f"  {text}", file=sys.stderr)


def campaign_file(tmp: Path, quick: bool) -> Path:
    """The paper campaign, or (quick) a copy holding its first experiments only."""
    if not quick:
        return PAPER
    text = PAPER.read_text()
    parts = text.split("\n[[experiment]]\n")
    keep = parts[0] + "".join("\n[[experiment]]\n" + p for p in parts[1 : 1 + QUICK_EXPERIMENTS])
    head, _, rest = keep.partition("[report]")
    tail = rest.split("\n\n", 1)[1] if "\n\n" in rest else ""
    path = tmp / "paper-quick.toml"
    path.write_text(head + tail)
    return path


async def campaign(tmp: Path, quick: bool) -> dict[str, float]:
    spec = load_campaign(campaign_file(tmp, quick))
    results = ResultsDir.create(tmp / "results", spec, None)
    t0 = time.perf_counter()
    result = await run_campaign(spec, results, progress=QuietProgress())  # type: ignore[arg-type]
    total = time.perf_counter() - t0
    t1 = time.perf_counter()
    build_report(report_inputs(spec, results, None), results.root)  # again, timed alone
    report_s = time.perf_counter() - t1
    return {
        "device_s": result.device_s,
        "wall_s": total - report_s,
        "report_s": report_s,
        "total_s": total,
        "samples": float(result.samples),
        "lost_samples": float(result.lost_samples),
        "failures": float(len(result.failures)),
    }


def hold_plan():
    kind = KINDS["position_step"]
    params, _ = check_params(
        kind.params,
        {
            "start_mm": 100.0,
            "target_mm": 120.0,
            "pre_s": OVERHEAD_DEVICE_S / 2,
            "duration_s": OVERHEAD_DEVICE_S,
        },
        "",
    )
    return kind.build(params)


async def bench_stream(tmp: Path) -> tuple[float, int, float]:
    """The executor on a plan recording OVERHEAD_DEVICE_S of device time: (wall s, ticks, bench CPU s)."""
    handle = await launch_emulator(plant="nonlinear", speed="max")
    try:
        client = await BoardClient.connect(handle.url)
        try:
            executor = PlanExecutor(
                client, DEFAULT_ACTUATOR_ADDRESS, EmulatorHands(client, DEFAULT_ACTUATOR_ADDRESS)
            )
            plan = hold_plan()
            cpu0 = time.process_time()
            t0 = time.perf_counter()
            await executor.run(plan, db_path=tmp / "overhead.db", experiment="hold", registers={})
            wall = time.perf_counter() - t0
            return wall, plan.end_tick, time.process_time() - cpu0
        finally:
            await client.close()
    finally:
        await handle.stop()


def bare_stream(url: str, ticks: int) -> tuple[float, int]:
    """Plain pyserial + codec: position hold, grant credit as the executor does, count telemetry samples."""
    board = DEFAULT_ACTUATOR_ADDRESS
    port = serial.serial_for_url(url, timeout=0.01)
    decoder = Decoder()
    seq = 0

    def send(msg_factory) -> None:
        nonlocal seq
        seq = (seq + 1) % 256
        port.write(encode(msg_factory(seq)))

    def reg(name: str, value: float, kind: DeviceKind = DeviceKind.ACTUATOR) -> tuple[int, int]:
        r = by_name(name, kind)
        return (r.address, to_raw(r, value, kind))

    send(lambda s: WriteRequest(board, s, (reg("POSITION_SETPOINT", 100.0), reg("MODE", int(Mode.POSITION)))))
    send(lambda s: StreamConfig(BRIDGE_ADDRESS, s, 1, (board,)))
    credit_addr = by_name("CREDIT_TICKS", DeviceKind.BRIDGE).address
    granted = seen = samples = 0
    t0 = time.perf_counter()
    while seen < ticks:
        while granted < ticks and granted - seen < LOCKSTEP_LOOKAHEAD_TICKS:
            n = min(LOCKSTEP_CHUNK_TICKS, ticks - granted)
            send(lambda s, n=n: WriteRequest(BRIDGE_ADDRESS, s, ((credit_addr, n),)))
            granted += n
        data = port.read(max(1, port.in_waiting))
        for event in decoder.feed(data):
            if isinstance(event, Telemetry):
                samples += len(event.samples)
                seen = max(seen, event.tick + 1)
    wall = time.perf_counter() - t0
    port.close()
    return wall, samples


async def bare(ticks: int) -> tuple[float, int]:
    handle = await launch_emulator(plant="nonlinear", speed="max")
    try:
        return await asyncio.to_thread(bare_stream, handle.url, ticks)
    finally:
        await handle.stop()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--quick", action="store_true", help=f"only the first {QUICK_EXPERIMENTS} experiments"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmpdir:
        tmp = Path(tmpdir)
        print("paper campaign on the built-in emulator:", file=sys.stderr)
        c = asyncio.run(campaign(tmp, args.quick))
        bench_wall, bench_samples, bench_cpu = asyncio.run(bench_stream(tmp))
        bare_wall, bare_samples = asyncio.run(bare(bench_samples))
    speedup = c["device_s"] / c["wall_s"]
    bench_us = bench_wall / max(bench_samples, 1) * 1e6
    bare_us = bare_wall / max(bare_samples, 1) * 1e6
    print(
        f"campaign: {c['device_s']:.1f} s device in {c['wall_s']:.1f} s wall -> {speedup:.1f}x real time "
        f"(target >= 20x); report {c['report_s']:.1f} s more ({c['device_s'] / c['total_s']:.1f}x with it); "
        f"{c['samples']:.0f} samples, {c['lost_samples']:.0f} lost, {c['failures']:.0f} failed runs"
    )
    print(
        f"per sample: bench {bench_us:.0f} us ({bench_samples} samples), bare pyserial client "
        f"{bare_us:.0f} us ({bare_samples} samples): overhead {bench_us - bare_us:.0f} us/sample, "
        f"ratio {bench_us / bare_us:.2f}; bench process CPU {bench_cpu / bench_samples * 1e6:.0f} us/sample"
    )
    print(
        json.dumps(
            {
                "device_s": round(c["device_s"], 3),
                "wall_s": round(c["wall_s"], 3),
                "speedup": round(speedup, 2),
                "report_s": round(c["report_s"], 3),
                "total_s": round(c["total_s"], 3),
                "speedup_with_report": round(c["device_s"] / c["total_s"], 2),
                "samples": int(c["samples"]),
                "lost_samples": int(c["lost_samples"]),
                "failed_runs": int(c["failures"]),
                "bench_us_per_sample": round(bench_us, 1),
                "bare_us_per_sample": round(bare_us, 1),
                "overhead_us_per_sample": round(bench_us - bare_us, 1),
                "bench_cpu_us_per_sample": round(bench_cpu / bench_samples * 1e6, 1),
                "quick": args.quick,
            }
        )
    )


if __name__ == "__main__":
    main()
