"""The paper campaign on the Python plant and on the C plant (``--plant-impl``), compared sample by sample.

    python3 benchmarks/bench_plant_impls.py               # the paper campaign, once each way
    python3 benchmarks/bench_plant_impls.py --campaign FILE

Runs ``python3 -m bench campaign run paper --out DIR --plant-impl python`` and the same with ``c``, as a
user runs them (the C side first, so that a cold build cache is not the Python side's advantage), then
compares the two results folders with :func:`bench.campaign.compare.compare_results`: every recorded
sample of every run, positions within one encoder count (0.01 mm) and forces within one ADC count, and
every verdict of both ``summary.json`` files. The wall times are printed beside (one pair: a rough figure;
``benchmarks/bench_plant.py`` measures the plants' speeds fairly).

Goal (the speed issue): the two give the same verdicts and positions within one encoder count for at least
99.9 % of the samples over the whole paper campaign. Last line: one JSON object.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(REPO))

from bench.campaign.compare import compare_results  # noqa: E402

GOAL_SHARE = 0.999


def run_campaign(campaign: str, out: Path, impl: str) -> float:
    """Wall time of ``campaign run`` with ``--plant-impl impl`` into ``out``; fails loudly if it fails."""
    argv = [sys.executable, "-m", "bench", "campaign", "run", campaign, "--out", str(out), "--json"]
    t0 = time.perf_counter()
    done = subprocess.run([*argv, "--plant-impl", impl], cwd=REPO, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        tail = done.stderr[-4000:]
        raise SystemExit(f"campaign run --plant-impl {impl} failed ({done.returncode}):\n{tail}")
    return wall


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default="paper", help="built-in campaign name or file (default paper)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="plant-impls-") as tmp:
        walls = {impl: run_campaign(args.campaign, Path(tmp) / impl, impl) for impl in ("c", "python")}
        agreement = compare_results(Path(tmp) / "python", Path(tmp) / "c")
    worst = sorted(agreement.runs, key=lambda r: r.position_within / max(r.samples, 1))[:3]
    print(
        f"{args.campaign}: {len(agreement.runs)} runs, {agreement.samples} samples; positions within one "
        f"count {agreement.position_share:.5%}, forces within one ADC count {agreement.force_share:.5%}; "
        f"largest difference {agreement.max_position_mm:.3f} mm, {agreement.max_force_n:.3f} N"
    )
    print(f"verdicts: {agreement.verdicts} compared, {len(agreement.differing_verdicts)} differ")
    for key, a, b in agreement.differing_verdicts:
        print(f"  {key}: python {a!r}, c {b!r}")
    for run in worst:
        print(f"  least agreeing run {run.run}: {run.position_within}/{run.samples} within one count")
    print(f"wall time (one pair): python {walls['python']:.1f} s, c {walls['c']:.1f} s")
    passed = agreement.position_share >= GOAL_SHARE and not agreement.differing_verdicts
    print(
        json.dumps(
            {
                "campaign": args.campaign,
                "runs": len(agreement.runs),
                "samples": agreement.samples,
                "position_share_within_1_count": agreement.position_share,
                "force_share_within_1_adc_count": agreement.force_share,
                "max_position_diff_mm": agreement.max_position_mm,
                "max_force_diff_n": agreement.max_force_n,
                "verdicts": agreement.verdicts,
                "differing_verdicts": len(agreement.differing_verdicts),
                "wall_python_s": walls["python"],
                "wall_c_s": walls["c"],
                "goal_share": GOAL_SHARE,
                "passed": passed,
            }
        )
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
