"""The Python emulator's lockstep speed beside an earlier commit's, the same workload on both trees.

Each tree runs, in a fresh process that imports that tree's packages, the workload of
``bench_emulator.py``'s in-process lockstep run written with only the API every tree since the speed issue
has (``emulator.app.build_bridge_for``, the protocol's messages): 1 and 8 boards in position control to the
end (a watchdog of 5 s, a KeepAlive listing them after every 50 ticks, the setpoint alternating every
2 s), telemetry every tick, no I/O. The two trees alternate, ``--repeats`` pairs, medians; a run whose
boards are not all still in position control with no fault at its end is refused (an idle board ticks
cheaper). The baseline tree is a git worktree of ``--ref``, removed afterwards.

Usage: ``python3 benchmarks/bench_emulator_ref.py [--ref 6172625] [--repeats 5] [--seconds 4]``. The last
line is one JSON object: the medians by tree and board count, and new / previous per board count.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
BOARD_COUNTS = (1, 8)
GOAL_RATIO = 0.95
"""The structure issue's bound: no slowdown beyond 5 %."""

WORKLOAD = """
import json, sys, time
from emulator.app import build_bridge_for
from emulator.config import EmulatorConfig
from protocol.codec import Decoder, encode
from protocol.constants import BRIDGE_ADDRESS, DEFAULT_ACTUATOR_ADDRESS, Mode, TICK_PERIOD_S
from protocol.messages import KeepAlive, ReadReply, ReadRequest, StreamConfig, WriteRequest
from protocol.registers import by_name

mode_r, setpoint_r, watchdog_r, faults_r = (by_name(n).address for n in
    ("MODE", "POSITION_SETPOINT", "WATCHDOG_MS", "FAULTS"))
n_boards, seconds = int(sys.argv[1]), float(sys.argv[2])
boards = tuple(DEFAULT_ACTUATOR_ADDRESS + i for i in range(n_boards))
bridge = build_bridge_for(EmulatorConfig(addresses=boards, plant="nonlinear", seed=0, speed=None))
for b in boards:
    writes = [(watchdog_r, 5000), (setpoint_r, 8000), (mode_r, Mode.POSITION)]
    bridge.receive_bytes(encode(WriteRequest(address=b, seq=1, writes=writes)))
bridge.receive_bytes(encode(StreamConfig(address=BRIDGE_ADDRESS, seq=1, period_ticks=1, boards=list(boards))))
bridge.take_outgoing()
ticks, seq = 0, 1
start = time.perf_counter()
while time.perf_counter() < start + seconds:
    for _ in range(50):
        bridge.tick()
        bridge.take_outgoing()
    ticks += 50
    seq = seq % 255 + 1
    if ticks % 200 == 0:
        value = (8000, 12000)[(ticks // 200) % 2]
        frames = [encode(WriteRequest(address=b, seq=seq, writes=[(setpoint_r, value)])) for b in boards]
        bridge.receive_bytes(b"".join(frames))
    else:
        bridge.receive_bytes(encode(KeepAlive(address=BRIDGE_ADDRESS, seq=seq, boards=boards)))
speed = ticks * TICK_PERIOD_S / (time.perf_counter() - start)
active = 0
for b in boards:
    seq = seq % 255 + 1
    bridge.receive_bytes(encode(ReadRequest(address=b, seq=seq, registers=[mode_r, faults_r])))
    for event in Decoder().feed(b"".join(bridge.take_outgoing())):
        if isinstance(event, ReadReply):
            values = event.as_dict()
            active += values.get(mode_r) == Mode.POSITION and values.get(faults_r) == 0
print(json.dumps({"speed_factor": speed, "active": active}))
"""


def run_once(tree: Path, boards: int, seconds: float) -> float:
    """x real time of the workload on ``tree`` (refused when a board left position control)."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, "-c", WORKLOAD, str(boards), str(seconds)],
        cwd=tempfile.gettempdir(), env=env, capture_output=True, text=True, check=False,
    )  # fmt: skip
    if done.returncode != 0:
        raise SystemExit(f"the workload failed on {tree}:\n{done.stderr[-3000:]}")
    result = json.loads(done.stdout.strip().splitlines()[-1])
    if result["active"] != boards:
        raise SystemExit(f"{tree}: {boards - result['active']} of {boards} boards left position control")
    return float(result["speed_factor"])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", default="6172625", help="the baseline commit (default: 6172625)")
    parser.add_argument("--repeats", type=int, default=5, help="alternating pairs per board count")
    parser.add_argument("--seconds", type=float, default=4.0, help="wall seconds per run")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-emulator-ref-") as tmp:
        previous = Path(tmp) / "previous"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(previous), args.ref],
                       check=True, capture_output=True)  # fmt: skip
        try:
            runs = measure({"new": REPO, "previous": previous}, args.repeats, args.seconds)
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(previous)],
                           check=False, capture_output=True)  # fmt: skip
    medians = {key: statistics.median(values) for key, values in runs.items()}
    ratios = {str(n): medians[f"new_{n}"] / medians[f"previous_{n}"] for n in BOARD_COUNTS}
    for n in BOARD_COUNTS:
        print(
            f"{n} board(s): new {medians[f'new_{n}']:.1f}x, {args.ref} {medians[f'previous_{n}']:.1f}x real "
            f"time: new / previous {ratios[str(n)]:.2f} (median of {args.repeats}; bound >= {GOAL_RATIO:g})"
        )
    passed = all(r >= GOAL_RATIO for r in ratios.values())
    summary = {"ref": args.ref, "medians_x": medians, "new_over_previous": ratios, "runs": runs}
    print(json.dumps({**summary, "goal_ratio": GOAL_RATIO, "passed": passed}))
    return 0


def measure(trees: dict[str, Path], repeats: int, seconds: float) -> dict[str, list[float]]:
    """Each tree's speed factors by board count, the trees alternating."""
    runs: dict[str, list[float]] = {f"{name}_{n}": [] for name in trees for n in BOARD_COUNTS}
    for rep in range(repeats):
        for n in BOARD_COUNTS:
            for name, tree in trees.items():
                runs[f"{name}_{n}"].append(run_once(tree, n, seconds))
                print(f"  pair {rep + 1}, {n} board(s), {name}: {runs[f'{name}_{n}'][-1]:.1f}x", flush=True)
    return runs


if __name__ == "__main__":
    sys.exit(main())
