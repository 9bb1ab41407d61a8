"""Measure what the paper's position step needs that the plant's mechanisms cannot give from a reset rig:
back-pressure in the exhausting chamber when a move starts.

Runs Table 1's sweep and the paper's step (the paper campaign's experiment column, in process: the replay
API, the campaign's plans and registers, the report's figures) on a plant twice: as given (its valves at
rest as it says; each run starts from the fixture's reset, chambers vented) and with valves that hold
both chambers shut at rest (closed centre) and chambers that start held at ``--held-bar`` bar (rod side;
the cap side at the pressure that balances it), which is how a rig with such valves rests after any
earlier move. The valve calibration of the given plant is used for both (the calibration procedure needs
chambers that vent at rest). Prints both sets of figures against the paper's.

Usage: ``python3 scripts/held_chambers.py [--params FILE] [--held-bar 6]``
"""

from __future__ import annotations

import argparse
import asyncio
import json
import sys
import tomllib
from pathlib import Path
from typing import Any

if __package__ in (None, ""):  # run as a script from a checkout: make the project importable
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.campaign.schema import merge_tables
from bench.fit.inprocess import calibrate_valves, run_plan
from bench.fit.paper import PaperTarget, _single, _sweep_figures
from bench.report.paper_data import TABLE1_POSITION
from emulator.replay import Replay

BORE_M, ROD_M, PA = 0.016, 0.006, 101_325.0


def balance_pa(p2: float, tables: dict[str, Any]) -> float:
    """The cap-side pressure that balances the rod side's ``p2`` (P1 A1 = P2 A2 + Pa Ar)."""
    import math

    cyl = tables.get("cylinder", {})
    a1 = math.pi * (cyl.get("bore_mm", BORE_M * 1e3) * 1e-3) ** 2 / 4
    ar = math.pi * (cyl.get("rod_mm", ROD_M * 1e3) * 1e-3) ** 2 / 4
    return (p2 * (a1 - ar) + PA * ar) / a1


def figures(target: PaperTarget, tables: dict[str, Any], calibration: dict[str, float]) -> dict[str, float]:
    runs = []
    for run in target.training_runs:
        if run.experiment.name not in target._table1_names:
            continue
        replay = Replay(merge_tables(tables, run.plant_params))
        runs.append(
            run_plan(
                replay,
                run.plan(),
                {**run.registers, **calibration},
                key=run.key,
                experiment=run.experiment.name,
                variant=run.variant,
                params=run.params,
            )
        )
    out = {
        f.name: f.value
        for f in _sweep_figures(
            runs, target._names["table1_sweep"], "Table 1", TABLE1_POSITION["experiment"], "fit"
        )
    }
    for field in ("rise_s", "settling_s", "overshoot_pct"):
        out[f"Table 1 paper step {field}"] = _single(runs, target._names["table1"], field)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, help="plant parameter file (default: the default plant)")
    parser.add_argument("--held-bar", type=float, default=6.0, help="rod-side pressure held at rest, bar abs")
    args = parser.parse_args(argv)
    tables: dict[str, Any] = {}
    if args.params:
        tables = tomllib.loads(args.params.read_text(encoding="utf-8"))
        tables.pop("kind", None)
    target = PaperTarget()
    calibration = asyncio.run(calibrate_valves(Replay(tables))).registers()
    p2 = args.held_bar * 1e5
    held = merge_tables(
        tables,
        {
            "valves": {"layout": "closed_centre"},
            "initial": {"pressure_1_pa": balance_pa(p2, tables), "pressure_2_pa": p2},
        },
    )
    result = {
        "calibration": calibration,
        "as_given": figures(target, tables, calibration),
        "held_chambers": figures(target, held, calibration),
        "paper": TABLE1_POSITION["experiment"],
    }
    for name in result["as_given"]:
        print(f"{name:40s} {result['as_given'][name]:8.3f}  held: {result['held_chambers'][name]:8.3f}")
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
