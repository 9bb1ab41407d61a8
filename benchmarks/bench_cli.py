"""Start-up time of the command line beside the interpreter's own, measured in the same run.

Each figure is the median wall time of a fresh process, over ``--repeats`` rounds; each round runs every
command once, in turn, so that load on a shared machine falls on all of them alike (one warm-up round first,
not counted: bytecode and disk cache):

- ``python_s``: ``python3 -c pass`` (the floor: interpreter and site start-up);
- ``serial_s``: ``python3 -c "import serial"`` (the smallest thing a serial tool needs);
- ``protocol_s``: ``python3 -c "import protocol"`` (what the wire protocol's import costs every command);
- ``help_s``, ``version_s``: ``python3 -m bench --help`` and ``--version`` (goal: under 0.3 s);
- ``info_s``: ``python3 -m bench info`` on the built-in emulator, which it starts and stops (goal: under
  1 s).

Ratios against ``python_s`` and ``serial_s`` say how much of each figure is the bench's own. Run:
``python3 benchmarks/bench_cli.py [--repeats N]``. The last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]

COMMANDS: dict[str, list[str]] = {
    "python_s": ["-c", "pass"],
    "serial_s": ["-c", "import serial"],
    "protocol_s": ["-c", "import protocol"],
    "help_s": ["-m", "bench", "--help"],
    "version_s": ["-m", "bench", "--version"],
    "info_s": ["-m", "bench", "info"],
}

GOALS_S: dict[str, float] = {"help_s": 0.3, "version_s": 0.3, "info_s": 1.0}


def environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(REPO), env.get("PYTHONPATH", "")) if p)
    return env


def timed(args: list[str], env: dict[str, str]) -> float:
    started = time.perf_counter()
    done = subprocess.run([sys.executable, *args], env=env, capture_output=True, check=False)
    elapsed = time.perf_counter() - started
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed (exit {done.returncode}):\n{done.stderr.decode()[-2000:]}")
    return elapsed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15, help="rounds measured (default %(default)s)")
    options = parser.parse_args(argv)
    env = environment()
    for args in COMMANDS.values():
        timed(args, env)
    samples: dict[str, list[float]] = {name: [] for name in COMMANDS}
    for _ in range(options.repeats):
        for name, args in COMMANDS.items():
            samples[name].append(timed(args, env))
    medians = {name: statistics.median(values) for name, values in samples.items()}
    result: dict[str, object] = {name: round(value, 4) for name, value in medians.items()}
    for name in ("protocol_s", "help_s", "version_s", "info_s"):
        result[f"{name[:-2]}_vs_python"] = round(medians[name] / medians["python_s"], 3)
        result[f"{name[:-2]}_vs_serial"] = round(medians[name] / medians["serial_s"], 3)
    result["own_s"] = {
        name: round(medians[name] - medians["python_s"], 4) for name in ("protocol_s", "help_s", "version_s")
    }
    result["goals_s"] = GOALS_S
    result["goals_met"] = {name: medians[name] < goal for name, goal in GOALS_S.items()}
    result["repeats"] = options.repeats
    result["spread_s"] = {name: round(max(v) - min(v), 4) for name, v in samples.items()}
    width = max(len(name) for name in COMMANDS)
    for name in COMMANDS:
        goal = GOALS_S.get(name)
        met = goal is not None and medians[name] < goal
        verdict = "" if goal is None else f"  goal < {goal:g} s: {'met' if met else 'MISSED'}"
        print(
            f"{name:<{width}}  median {medians[name]:.3f} s  ({medians[name] / medians['python_s']:.2f} x "
            f"python3 -c pass, {medians[name] / medians['serial_s']:.2f} x import serial){verdict}"
        )
    print(json.dumps(result, sort_keys=True))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
