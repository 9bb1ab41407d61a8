"""Run a whole campaign on each firmware and compare the summaries byte for byte and every sample.

``pneumo-bench campaign run NAME --firmware F --out DIR/F`` for every firmware asked (the Python firmware
first: it is the reference), then each ``summary.json`` is compared with the Python one as bytes, after two
substitutions that name no behaviour: the ``"firmware"`` fields (the campaign section's, what the run
is meant to differ in, and the top level's, the target and build each column's board reported) and the
results directory's own path (where the databases are). Anything else that
differs is printed, value by value (``scripts/compare_summary.py``), and the script exits 1. The run
databases are compared too, every run, sample and gap of the whole campaign against the Python
firmware's (``scripts/compare_firmware.py``): the telemetry is identical, or the script exits 1.

Usage: ``python3 scripts/firmware_campaign.py [--campaign paper] [--firmware python c avr] [--out DIR]``
(the paper campaign: about 2 minutes on the Python and C firmware, 3.5 on the AVR image, on 2 cores).
The last line is one JSON object: per firmware the wall time, runs done and failures, whether its
summary equals the Python one, and how many of the campaign's samples it holds and how many differ.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from scripts.compare_firmware import compare_folders  # noqa: E402
from scripts.compare_summary import differences  # noqa: E402


def run_campaign(campaign: str, firmware: str, out: Path) -> dict[str, Any]:
    """One ``campaign run`` (from this checkout); its JSON summary line and wall time."""
    command = [sys.executable, "-m", "bench", "campaign", "run", campaign, "--firmware", firmware, "--out",
               str(out), "--json"]  # fmt: skip
    start = time.perf_counter()
    result = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, check=False)
    wall_s = time.perf_counter() - start
    lines = [line for line in result.stdout.splitlines() if line.startswith("{")]
    if not lines:
        shown = " ".join(command)
        raise SystemExit(f"{shown} printed no summary (exit {result.returncode}):\n{result.stderr}")
    return {**json.loads(lines[-1]), "wall_s": round(wall_s, 1), "exit": result.returncode}


def comparable(summary: Path) -> str:
    """The summary's text without its firmware fields (the one asked for, and the target and build each
    column's board reported) and with its results directory as a placeholder."""
    data = json.loads(summary.read_text())
    data["campaign"].pop("firmware", None)
    data.pop("firmware", None)
    return json.dumps(data, indent=1, sort_keys=True).replace(str(summary.parent), "<results>")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--campaign", default="paper")
    parser.add_argument("--firmware", nargs="+", default=["python", "c", "avr"])
    parser.add_argument("--out", type=Path, help="results folder (default: a temporary one)")
    args = parser.parse_args()
    firmwares = ["python", *(f for f in args.firmware if f != "python")]
    with tempfile.TemporaryDirectory() as tmp:
        out = args.out or Path(tmp)
        results = {f: run_campaign(args.campaign, f, out / f) for f in firmwares}
        reference = comparable(out / "python" / "summary.json")
        report: dict[str, Any] = {}
        for firmware, result in results.items():
            summary = out / firmware / "summary.json"
            text = comparable(summary)
            found = [] if text == reference else differences(json.loads(reference), json.loads(text))
            telemetry = compare_folders(out / "python", out / firmware)
            report[firmware] = {
                "wall_s": result["wall_s"],
                "device_s": result.get("device_s"),
                "runs_done": result.get("runs_done"),
                "failures": len(result.get("failures", [])),
                "summary_equals_python": text == reference,
                "differences": len(found),
                "databases": telemetry["databases"],
                "samples": telemetry["samples"],
                "differing_samples": telemetry["differing_samples"],
                "telemetry_identical": telemetry["identical"],
            }
            print(f"{firmware}: {result.get('runs_done')} runs, {len(result.get('failures', []))} failed, "
                  f"{result['wall_s']} s; summary {'equals' if text == reference else 'differs from'} "
                  f"the Python firmware's; {telemetry['samples']} samples in {telemetry['databases']} run "
                  f"databases, {telemetry['differing_samples']} differ")  # fmt: skip
            for line in found[:20]:
                print(f"  {line}")
            for run in telemetry["runs_differing"][:20]:
                print(f"  {run['db']}: {run['differing']} differ, first {run['first']}; {run['problems']}")
    print(json.dumps({"campaign": args.campaign, "firmwares": report}))
    same = all(
        r["summary_equals_python"] and r["telemetry_identical"] and not r["failures"] for r in report.values()
    )
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
