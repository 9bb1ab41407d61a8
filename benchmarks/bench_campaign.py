"""The paper campaign's device time over its wall time, report included, beside the previous main's.

    python3 benchmarks/bench_campaign.py                  # 5 pairs, the previous main = merge-base with main
    python3 benchmarks/bench_campaign.py --ref 8d4ece3    # another baseline commit
    python3 benchmarks/bench_campaign.py --quick          # the campaign's first experiments, 3 pairs

What is timed is what a user waits for: ``python3 -m bench campaign run paper --out DIR`` from start to
exit (interpreter start, emulator launches, valve calibration, every run, the report and its figures).
Its device time is the campaign's (``campaign check --json``: the runs' plans; the calibration's device
time is not counted). The baseline is the same command in a git worktree of ``--ref`` (by default the
merge-base of HEAD and ``main``: the main this tree branched from), run in the same session, alternating
which goes first in each pair, so load on a shared machine falls on both alike. No warm-up run is
discarded: both trees start from the same warm disk cache after the first pair.

The goal is the issue's: at least 100x real time, report included (median of at least 5 runs). The
ceiling analysis says what 300x would need (printed with the result: the share of the wall time that the
report and the start-up take, measured here from this tree's own timings).

Last line: one JSON object with ``device_s``, ``wall_s``, ``speedup_with_report`` (the median), the
baseline's, their ratio and the goal.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
PAPER = "paper"
GOAL_X = 100.0
"""The issue's goal: the paper campaign at 100x device time over wall time, its report included."""
STRETCH_X = 300.0
"""What the ceiling analysis is asked about."""
QUICK_EXPERIMENTS = 3
DEFAULT_REPEATS = 5


def merge_base(ref: str) -> str:
    out = subprocess.run(
        ["git", "-C", str(REPO), "merge-base", "HEAD", ref], capture_output=True, text=True, check=True
    )
    return out.stdout.strip()


def quick_campaign(tree: Path, tmp: Path) -> Path:
    """The tree's paper campaign holding only its first experiments (and none of its report tables)."""
    text = (tree / "bench" / "campaigns" / "paper.toml").read_text()
    parts = text.split("\n[[experiment]]\n")
    keep = parts[0] + "".join("\n[[experiment]]\n" + p for p in parts[1 : 1 + QUICK_EXPERIMENTS])
    head, _, rest = keep.partition("[report]")
    tail = rest.split("\n\n", 1)[1] if "\n\n" in rest else ""
    path = tmp / f"paper-quick-{tree.name}.toml"
    path.write_text(head + tail)
    return path


def bench(tree: Path, *args: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bench", *args], cwd=tree, env=env, capture_output=True, text=True, check=False
    )


def tree_env(tree: Path) -> dict[str, str]:
    """The environment that imports ``tree``'s packages, not an installed copy."""
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def device_s(tree: Path, campaign: str) -> float:
    done = bench(tree, "campaign", "check", campaign, "--json", env=tree_env(tree))
    if done.returncode != 0:
        raise SystemExit(f"campaign check failed in {tree}:\n{done.stderr[-2000:]}")
    return float(json.loads(done.stdout)["device_s"])


def run_once(tree: Path, campaign: str, out: Path) -> float:
    """Wall seconds of one ``campaign run`` in ``tree``, report included; the results folder removed."""
    t0 = time.perf_counter()
    done = bench(tree, "campaign", "run", campaign, "--out", str(out), env=tree_env(tree))
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise SystemExit(f"campaign run failed in {tree} (exit {done.returncode}):\n{done.stderr[-3000:]}")
    if not (out / "report.md").exists():
        raise SystemExit(f"campaign run in {tree} wrote no report")
    shutil.rmtree(out, ignore_errors=True)
    return wall


def report_s(tree: Path, campaign: str, out: Path) -> float:
    """This tree's ``campaign report DIR`` alone, on a results folder it made (for the ceiling)."""
    done = bench(tree, "campaign", "run", campaign, "--out", str(out), env=tree_env(tree))
    if done.returncode != 0:
        raise SystemExit(f"campaign run failed in {tree}:\n{done.stderr[-3000:]}")
    t0 = time.perf_counter()
    again = bench(tree, "campaign", "report", str(out), env=tree_env(tree))
    wall = time.perf_counter() - t0
    if again.returncode != 0:
        raise SystemExit(f"campaign report failed in {tree}:\n{again.stderr[-3000:]}")
    shutil.rmtree(out, ignore_errors=True)
    return wall


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add = parser.add_argument
    add("--ref", default=None, help="baseline commit (default: merge-base of HEAD and main)")
    add("--repeats", type=int, default=None, help=f"pairs (default {DEFAULT_REPEATS}; quick 3)")
    add("--quick", action="store_true", help=f"only the first {QUICK_EXPERIMENTS} experiments")
    add("--report-alone", action="store_true", help="also time `campaign report DIR` once")
    args = parser.parse_args(argv)
    repeats = args.repeats or (3 if args.quick else DEFAULT_REPEATS)
    ref = args.ref or merge_base("main")
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as tmpdir:
        tmp = Path(tmpdir)
        previous = tmp / "previous"
        subprocess.run(
            ["git", "-C", str(REPO), "worktree", "add", "--detach", str(previous), ref],
            check=True,
            capture_output=True,
        )
        try:
            trees = {"new": REPO, "previous": previous}
            campaigns = {n: str(quick_campaign(t, tmp)) if args.quick else PAPER for n, t in trees.items()}
            device = {n: device_s(t, campaigns[n]) for n, t in trees.items()}
            walls: dict[str, list[float]] = {"new": [], "previous": []}
            for repeat in range(repeats):
                order = ["new", "previous"] if repeat % 2 == 0 else ["previous", "new"]
                for name in order:
                    walls[name].append(run_once(trees[name], campaigns[name], tmp / f"out-{name}-{repeat}"))
                speeds = {n: device[n] / walls[n][-1] for n in walls}
                print(
                    f"pair {repeat + 1}: new {walls['new'][-1]:.1f} s ({speeds['new']:.1f}x), "
                    f"previous {walls['previous'][-1]:.1f} s ({speeds['previous']:.1f}x)",
                    file=sys.stderr,
                )
            alone = report_s(REPO, campaigns["new"], tmp / "out-report") if args.report_alone else None
        finally:
            subprocess.run(
                ["git", "-C", str(REPO), "worktree", "remove", "--force", str(previous)],
                check=False,
                capture_output=True,
            )
    wall = {n: statistics.median(v) for n, v in walls.items()}
    speed = {n: device[n] / wall[n] for n in wall}
    pairs = zip(walls["new"], walls["previous"], strict=True)
    ratios = [(device["new"] / a) / (device["previous"] / b) for a, b in pairs]
    ratio = statistics.median(ratios)
    stretch_wall = device["new"] / STRETCH_X
    verdict = "met" if speed["new"] >= GOAL_X else "MISSED"
    print(
        f"paper campaign{' (quick)' if args.quick else ''}: {device['new']:.1f} s device time in "
        f"{wall['new']:.1f} s wall, report included -> {speed['new']:.1f}x real time "
        f"(goal >= {GOAL_X:g}x: {verdict}); previous main {ref[:7]}: {speed['previous']:.1f}x; "
        f"new / previous {ratio:.2f}x (median of {repeats} interleaved pairs). {STRETCH_X:g}x would need "
        f"the whole campaign within {stretch_wall:.1f} s: {wall['new'] / stretch_wall:.1f}x less wall time "
        "than now" + (f"; the report alone takes {alone:.1f} s" if alone is not None else "")
    )
    print(
        json.dumps(
            {
                "device_s": round(device["new"], 3),
                "wall_s": round(wall["new"], 3),
                "speedup_with_report": round(speed["new"], 2),
                "previous_ref": ref,
                "previous_wall_s": round(wall["previous"], 3),
                "previous_speedup_with_report": round(speed["previous"], 2),
                "ratio_new_over_previous": round(ratio, 3),
                "walls_s": [round(w, 3) for w in walls["new"]],
                "previous_walls_s": [round(w, 3) for w in walls["previous"]],
                "repeats": repeats,
                "report_alone_s": None if alone is None else round(alone, 3),
                "goal_speedup_with_report": GOAL_X,
                "goal_met": speed["new"] >= GOAL_X,
                "quick": args.quick,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
