"""Reliability: fuzzed frames into the decoder, a campaign over a faulty link, SIGKILL loss, and the campaign
speed beside the previous main's.

    python3 benchmarks/bench_reliability.py                 # about 4 minutes
    python3 benchmarks/bench_reliability.py --quick         # fewer of everything, about 2 minutes
    python3 benchmarks/bench_reliability.py --ref 62b62a1   # the previous main to compare the speed with

- **Fuzz**: frames of every request and reply type, encoded, then each mutated once (a bit flipped, a byte
  deleted, inserted or replaced, the frame cut short) and fed to the Python decoder with a delimiter after
  it. ``fuzz_exceptions``: inputs that raised; ``false_accepts``: inputs decoded as a valid message that is
  not the original (a corruption the frame check let through).
- **Fault campaign**: every experiment kind of the paper campaign, short runs, over BER 1e-4 and 1 % byte
  drop both ways (tests/helpers/campaigns/every_kind_short.toml): runs completed of runs, and window ticks
  neither stored nor counted in a gap (``uncounted_lost_samples``, goal 0).
- **SIGKILL**: the short campaign killed at moments over a recording window; the largest number of window
  ticks the emulator ran beyond the last committed one, in seconds of device time (goal <= 0.2).
- **Speed**: a short campaign valid in both versions, run by this tree and by ``--ref`` (checked out in a
  temporary worktree), interleaved, device seconds per wall second; the ratio new / previous (goal >= 0.9)
  is the median over the repeats.

Last line: one JSON object with the keys of the reliability issue.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "tests"))
sys.path.insert(0, str(REPO))

from helpers.durability import (  # noqa: E402
    KILLED_CAMPAIGN,
    fault_campaign,
    kill_campaign,
    kill_moments,
    timed_campaign,
    vertical_plant_file,
)
from helpers.processes import emulator_process  # noqa: E402

from protocol.codec import Decoder, FrameError, encode  # noqa: E402
from protocol.constants import BRIDGE_ADDRESS, ErrorCode  # noqa: E402
from protocol.messages import (  # noqa: E402
    BoardSample,
    ErrorReply,
    IdentifyRequest,
    KeepAlive,
    ReadReply,
    ReadRequest,
    StreamConfig,
    SyncEntry,
    SyncWrite,
    Telemetry,
    WriteReply,
    WriteRequest,
)

DEFAULT_REF = "62b62a1"
"""The main this work started from."""

SPEED_CAMPAIGN = """
[campaign]
name = "speed"
seed = 1
[columns.simulation]
plant = "linear"
registers = { FORCE_LIMIT = 0 }
[columns.experiment]
plant = "nonlinear"
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 100.0
target_mm = 20.0
pre_s = 1.0
duration_s = 5.0
[[experiment]]
name = "fstep"
kind = "force_step"
clamp_mm = 100.0
target_n = 80.0
pre_s = 1.0
duration_s = 4.0
[[experiment]]
name = "comp"
kind = "compliance"
start_mm = 50.0
target_mm = 100.0
ks_n_per_mm = [2.0, 0.5]
pre_s = 1.0
duration_s = 8.0
"""
"""A campaign both the previous main and this tree accept."""


def _messages() -> list[bytes]:
    telemetry = Telemetry(
        BRIDGE_ADDRESS,
        7,
        123_456,
        tuple(BoardSample(0x10 + i, 12_000, -12, 87, 12_000, 2, 33, 0) for i in range(4)),
    )
    return [
        encode(m)
        for m in (
            IdentifyRequest(0x10, 1),
            ReadRequest(0x10, 2, (0x13, 0x02, 0x05)),
            WriteRequest(0x10, 3, ((0x13, 15_000), (0x02, 2))),
            SyncWrite(0, 4, 1000, (SyncEntry(0x10, 0x13, 9000), SyncEntry(0x11, 0x13, 9100))),
            StreamConfig(BRIDGE_ADDRESS, 5, 1, (0x10, 0x11)),
            KeepAlive(BRIDGE_ADDRESS, 6, (0x10,)),
            ReadReply(0x10, 2, ((0x13, 10_000), (0x02, 2))),
            WriteReply(0x10, 3, 5000),
            ErrorReply(0x10, 4, ErrorCode.OUT_OF_RANGE, 0x13),
            telemetry,
        )
    ]


def _mutate(frame: bytes, rng: random.Random) -> bytes:
    body = bytearray(frame[:-1])  # without the delimiter
    what = rng.randrange(5)
    k = rng.randrange(len(body))
    if what == 0:
        body[k] ^= 1 << rng.randrange(8)
    elif what == 1:
        del body[k]
    elif what == 2:
        body.insert(k, rng.randrange(1, 256))
    elif what == 3:
        body[k] = rng.randrange(1, 256)
    else:
        del body[k:]
    return bytes(body)


def fuzz(inputs: int, seed: int = 1) -> tuple[int, int]:
    """(exceptions, false accepts) over ``inputs`` mutated frames."""
    frames = _messages()
    originals = set(frames)
    rng = random.Random(seed)
    decoder = Decoder()
    exceptions = false_accepts = 0
    for _ in range(inputs):
        mutated = _mutate(rng.choice(frames), rng)
        try:
            events = decoder.feed(mutated + b"\x00")
        except Exception:
            exceptions += 1
            decoder = Decoder()
            continue
        for event in events:
            if not isinstance(event, FrameError) and encode(event) not in originals:
                false_accepts += 1
    return exceptions, false_accepts


def _speed_once(tree: Path, campaign: Path, out: Path) -> float:
    done = subprocess.run(
        [sys.executable, "-m", "bench", "campaign", "run", str(campaign), "--out", str(out), "--json"],
        cwd=tree,
        capture_output=True,
        text=True,
        check=False,
        env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"},
    )
    if done.returncode != 0:
        raise SystemExit(f"campaign failed in {tree}:\n{done.stderr[-2000:]}")
    last = json.loads(done.stdout.strip().splitlines()[-1])
    return float(last["device_s"]) / float(last["wall_s"])


def speed_ratio(ref: str, repeats: int, tmp: Path) -> tuple[float, list[float], list[float]]:
    """Median of (this tree's device s per wall s) / (the ref's), interleaved."""
    old_tree = tmp / "ref"
    subprocess.run(
        ["git", "-C", str(REPO), "worktree", "add", "--detach", str(old_tree), ref],
        check=True,
        capture_output=True,
    )
    try:
        campaign = tmp / "speed.toml"
        campaign.write_text(SPEED_CAMPAIGN)
        new, old = [], []
        runs = 0
        for k in range(repeats + 1):
            order = [(REPO, new), (old_tree, old)] if k % 2 else [(old_tree, old), (REPO, new)]
            for tree, into in order:
                runs += 1
                value = _speed_once(tree, campaign, tmp / f"speed-{runs}")
                if k:  # the first round warms up both trees (bytecode, disk cache)
                    into.append(value)
        ratios = [n / o for n, o in zip(new, old, strict=True)]
        return statistics.median(ratios), new, old
    finally:
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "remove", "--force", str(old_tree)],
            check=False,
            capture_output=True,
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer fuzz inputs, kills and repeats")
    parser.add_argument("--ref", default=DEFAULT_REF, help=f"the previous main (default {DEFAULT_REF})")
    parser.add_argument("--seed", type=int, default=1)
    options = parser.parse_args(argv)
    inputs = 200_000 if options.quick else 1_000_000
    kills = 4 if options.quick else 8
    repeats = 1 if options.quick else 3
    rng = random.Random(options.seed)

    t0 = time.perf_counter()
    exceptions, false_accepts = fuzz(inputs, options.seed)
    print(
        f"fuzz: {inputs} inputs, {exceptions} exceptions, {false_accepts} false accepts "
        f"({time.perf_counter() - t0:.0f} s)"
    )

    with tempfile.TemporaryDirectory(prefix="bench-reliability-") as tmp_name:
        tmp = Path(tmp_name)
        with emulator_process(
            ("--tcp", "0", "--plant-params", str(vertical_plant_file(tmp))), seed=4
        ) as info:
            faulty = fault_campaign(info["tcp"], tmp / "faulty", 10_000, 100)
        completed = sum(1 for status, *_ in faulty.windows.values() if status == "completed")
        print(
            f"fault campaign: {completed} of {len(faulty.windows)} runs completed, "
            f"{faulty.uncounted_lost} uncounted lost samples, link {faulty.result.link}"
        )

        with emulator_process(("--tcp", "0"), seed=2) as info:
            url = info["tcp"]
            span_s, first_s, report_s = timed_campaign(
                ["run", str(KILLED_CAMPAIGN), "--port", url, "--out", str(tmp / "ref-run")]
            )
            window_s = (report_s - first_s) / 2
            moments = [m for m in kill_moments(rng, kills, span_s, window_s) if m[0]]
            results = [
                kill_campaign(url, tmp / f"kill{k}", at_s, after_window_opens=True)
                for k, (_, at_s) in enumerate(moments)
            ]
        measured = [r.loss_ticks for r in results if r.loss_ticks is not None]
        max_lost_s = (max(measured) if measured else 0) * 0.01
        print(
            f"SIGKILL: {len(results)} kills in recording windows, {len(measured)} measured, "
            f"losses (ticks) {measured}"
        )

        ratio, new, old = speed_ratio(options.ref, repeats, tmp)
        print(
            f"campaign speed (device s per wall s): this tree {new}, {options.ref} {old}; "
            f"median ratio {ratio:.3f}"
        )

    print(
        json.dumps(
            {
                "fuzz_inputs": inputs,
                "fuzz_exceptions": exceptions,
                "false_accepts": false_accepts,
                "fault_runs_completed": completed,
                "fault_runs_total": len(faulty.windows),
                "uncounted_lost_samples": faulty.uncounted_lost,
                "sigkill_kills": len(results),
                "sigkill_measured": len(measured),
                "sigkill_max_device_s_lost": round(max_lost_s, 3),
                "campaign_speed_ratio_vs_previous": round(ratio, 3),
                "campaign_speed_new": [round(v, 2) for v in new],
                "campaign_speed_previous": [round(v, 2) for v in old],
                "previous": options.ref,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
