"""Run one benchmark of this tree and of an earlier commit, interleaved, and compare their medians.

    python benchmarks/interleave.py --ref 62b62a1 --script bench_campaign.py --key wall_s --repeats 5
    python benchmarks/interleave.py --ref HEAD~3 --script bench_emulator.py --key lockstep_ticks_per_s \\
        --higher-is-better -- --quick
    python benchmarks/interleave.py --ref 6172625 --script bench_emulator_ref.py --this-script \\
        --key speed_factor --higher-is-better -- 1 4

With ``--this-script`` both trees run this checkout's copy of the script, each with its own packages first on
``PYTHONPATH``: for a workload written after the earlier commit, using only API both trees have.

Both commits (``--ref`` and ``--new``, HEAD by default) are checked out into temporary git worktrees
(removed afterwards), so editing the working tree meanwhile changes nothing. Each tree runs the benchmark
once to warm up (bytecode, disk cache; not counted), then each repeat runs it once in each tree,
alternating which goes first, so load on a shared machine falls on both alike. Every benchmark prints one
JSON object as its last line; ``--key`` names the figure compared. The ratio is new / previous (for a
"higher is better" figure, previous / new), so a ratio above 1 is a slowdown; the check passes when the
median ratio is within ``--tolerance`` (5 % by default).

Last line: one JSON object with the per-tree medians, the ratio and whether it passed.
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


def run_once(tree: Path, script: str, args: list[str], key: str, this_script: bool = False) -> float:
    """Run ``benchmarks/<script>`` in ``tree`` (this checkout's copy on ``tree``'s packages with
    ``this_script``) and return ``key`` of its last JSON line."""
    path = (REPO if this_script else tree) / "benchmarks" / script
    env = dict(os.environ, PYTHONPATH=str(tree)) if this_script else None
    result = subprocess.run(
        [sys.executable, str(path), *args],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if result.returncode != 0:
        raise SystemExit(f"{script} failed in {tree} (exit {result.returncode}):\n{result.stderr[-2000:]}")
    last = result.stdout.strip().splitlines()[-1]
    value = json.loads(last)
    for part in key.split("."):
        value = value[part]
    return float(value)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--ref", required=True, help="the earlier commit (e.g. the previous main)")
    parser.add_argument("--new", default="HEAD", help="the commit measured against it (default HEAD)")
    parser.add_argument("--script", required=True, help="file name in benchmarks/")
    parser.add_argument("--key", required=True, help="the figure to compare (dots reach into objects)")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--tolerance", type=float, default=0.05)
    parser.add_argument("--higher-is-better", action="store_true", help="e.g. a speed, not a time")
    parser.add_argument(
        "--this-script", action="store_true", help="run this checkout's script in both trees (see above)"
    )
    parser.add_argument("args", nargs="*", help="arguments for the benchmark (after --)")
    options = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="interleave-") as tmp:
        previous, new = Path(tmp) / "previous", Path(tmp) / "new"
        for tree, ref in ((previous, options.ref), (new, options.new)):
            subprocess.run(
                ["git", "-C", str(REPO), "worktree", "add", "--detach", str(tree), ref],
                check=True,
                capture_output=True,
            )

        def measure(tree: Path) -> float:
            return run_once(tree, options.script, options.args, options.key, options.this_script)

        try:
            for tree in (new, previous):
                measure(tree)
            new_values: list[float] = []
            old_values: list[float] = []
            for repeat in range(options.repeats):
                order = [(new, new_values), (previous, old_values)]
                if repeat % 2:
                    order.reverse()
                for tree, values in order:
                    values.append(measure(tree))
                print(f"repeat {repeat + 1}: new {new_values[-1]:.4g}, previous {old_values[-1]:.4g}")
        finally:
            for tree in (new, previous):
                subprocess.run(
                    ["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], check=False
                )
    new_median = statistics.median(new_values)
    old_median = statistics.median(old_values)
    ratios = [
        (o / n if options.higher_is_better else n / o) for n, o in zip(new_values, old_values, strict=True)
    ]
    ratio = statistics.median(ratios)
    passed = ratio <= 1.0 + options.tolerance
    print(
        f"{options.script} {options.key}: median new {new_median:.4g}, previous {old_median:.4g}; "
        f"slowdown ratio {ratio:.3f} (median of {len(ratios)} paired runs; "
        f"limit {1 + options.tolerance:.2f}): "
        f"{'ok' if passed else 'SLOWER'}"
    )
    print(
        json.dumps(
            {
                "script": options.script,
                "key": options.key,
                "ref": options.ref,
                "new_ref": options.new,
                "repeats": options.repeats,
                "new_median": new_median,
                "previous_median": old_median,
                "slowdown_ratio": ratio,
                "tolerance": options.tolerance,
                "passed": passed,
                "new": new_values,
                "previous": old_values,
            }
        )
    )
    return 0 if passed else 1


if __name__ == "__main__":
    sys.exit(main())
