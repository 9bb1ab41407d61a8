"""Compare two campaign results folders sample by sample: the same runs, the same telemetry, every field.

Made to hold the firmwares against each other: run the same campaign with ``--firmware python`` and with
``--firmware c`` into two folders, then

    python3 scripts/compare_firmware.py results/paper-python results/paper-c

compares every run database of the first folder with the one at the same place in the second: the runs in
it (experiment, status), and each run's samples in recording order, every telemetry field (position, force
ADC count and force, PWM, setpoint, mode, status, faults) and the tick relative to the run's start, and its
gaps. ``summary.json`` is compared too, apart from its ``firmware`` field (which names what ran) and the
keys that name a place (``db``, ``file``, ``sha256``, absolute paths). Prints one line per run that
differs (the first differing sample and how many differ), then a total line, and with ``--json`` one JSON
object as the last line. Exit 0: every sample and the summaries identical; 1: not; 2: a folder is not a
campaign results folder.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from compare_summary import IGNORED_KEYS, differences

SAMPLE_FIELDS: tuple[str, ...] = (
    "board",
    "position_mm",
    "force_n",
    "force_adc",
    "pwm",
    "setpoint",
    "mode",
    "status",
    "faults",
)
"""The telemetry fields compared (a field a database lacks is left out of the comparison)."""

SUMMARY_IGNORED_KEYS: frozenset[str] = IGNORED_KEYS | {"firmware"}
"""summary.json keys not compared: the firmware that ran, and what names a place."""


@dataclass
class RunComparison:
    """One run database of the first folder against the same one of the second."""

    path: str
    samples: int = 0
    differing: int = 0
    first: str | None = None
    problems: list[str] = field(default_factory=list)

    @property
    def identical(self) -> bool:
        return not self.problems and self.differing == 0


def _columns(conn: sqlite3.Connection, table: str) -> list[str]:
    return [row[1] for row in conn.execute(f"PRAGMA table_info({table})")]


def _runs(conn: sqlite3.Connection) -> list[tuple[int, str, str, int]]:
    return list(conn.execute("SELECT run_id, experiment, status, start_tick FROM runs ORDER BY run_id"))


def _samples(
    conn: sqlite3.Connection, run_id: int, start_tick: int, fields: Sequence[str]
) -> Iterator[tuple]:
    query = f"SELECT tick, {', '.join(fields)} FROM samples WHERE run_id = ? ORDER BY board, tick"
    for row in conn.execute(query, (run_id,)):
        yield (row[0] - start_tick, *row[1:])


def _gaps(conn: sqlite3.Connection, run_id: int, start_tick: int) -> list[tuple]:
    if "gaps" not in {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}:
        return []
    columns = [c for c in _columns(conn, "gaps") if c not in ("run_id", "first_tick", "last_tick")]
    rows = conn.execute(
        f"SELECT first_tick, last_tick, {', '.join(columns)} FROM gaps WHERE run_id = ? ORDER BY board, "
        "first_tick",
        (run_id,),
    )
    return [(a - start_tick, b - start_tick, *rest) for a, b, *rest in rows]


def compare_databases(first: Path, second: Path, label: str) -> RunComparison:
    """Every run, sample and gap of ``first`` against ``second``."""
    result = RunComparison(label)
    a = sqlite3.connect(f"file:{first}?mode=ro", uri=True)
    b = sqlite3.connect(f"file:{second}?mode=ro", uri=True)
    try:
        fields = [f for f in SAMPLE_FIELDS if f in _columns(a, "samples") and f in _columns(b, "samples")]
        runs_a, runs_b = _runs(a), _runs(b)
        names_a, names_b = [r[1:3] for r in runs_a], [r[1:3] for r in runs_b]
        if names_a != names_b:
            result.problems.append(f"runs differ: {names_a} against {names_b}")
            return result
        for (id_a, name, _, start_a), (id_b, _, _, start_b) in zip(runs_a, runs_b, strict=True):
            rows_a = list(_samples(a, id_a, start_a, fields))
            rows_b = list(_samples(b, id_b, start_b, fields))
            result.samples += len(rows_a)
            if len(rows_a) != len(rows_b):
                result.problems.append(f"run {name}: {len(rows_a)} samples against {len(rows_b)}")
            for row_a, row_b in zip(rows_a, rows_b, strict=False):
                if row_a != row_b:
                    result.differing += 1
                    if result.first is None:
                        what = [
                            f"{n} {x!r} != {y!r}"
                            for n, x, y in zip(("tick", *fields), row_a, row_b, strict=True)
                            if x != y
                        ]
                        result.first = f"run {name}, tick {row_a[0]} of the run: {', '.join(what)}"
            if _gaps(a, id_a, start_a) != _gaps(b, id_b, start_b):
                result.problems.append(f"run {name}: the gaps differ")
    finally:
        a.close()
        b.close()
    return result


def summary_differences(old: Any, new: Any) -> list[str]:
    """Where two summary.json documents differ (``/key[index]`` paths), ignoring
    :data:`SUMMARY_IGNORED_KEYS` and absolute paths (scripts/compare_summary.py's comparison)."""
    return differences(old, new, ignored=SUMMARY_IGNORED_KEYS)


def compare_folders(first: Path, second: Path) -> dict[str, Any]:
    """Every run database and the summaries of two results folders; a JSON-friendly verdict."""
    for folder in (first, second):
        if not (folder / "runs").is_dir():
            raise FileNotFoundError(f"{folder} is not a campaign results folder (no runs/ in it)")
    dbs_a = sorted(p.relative_to(first) for p in (first / "runs").rglob("*.db"))
    dbs_b = sorted(p.relative_to(second) for p in (second / "runs").rglob("*.db"))
    missing = sorted({str(p) for p in dbs_a} ^ {str(p) for p in dbs_b})
    runs = [compare_databases(first / p, second / p, str(p)) for p in dbs_a if (second / p).exists()]
    summaries: list[str] = []
    if (first / "summary.json").is_file() and (second / "summary.json").is_file():
        summaries = summary_differences(
            json.loads((first / "summary.json").read_text()),
            json.loads((second / "summary.json").read_text()),
        )
    else:
        summaries = ["summary.json missing in a folder"]
    firmware = [_firmware(first), _firmware(second)]
    return {
        "databases": len(runs),
        "samples": sum(r.samples for r in runs),
        "differing_samples": sum(r.differing for r in runs),
        "runs_differing": [
            {"db": r.path, "differing": r.differing, "first": r.first, "problems": r.problems}
            for r in runs
            if not r.identical
        ],
        "only_in_one": missing,
        "summary_differences": summaries,
        "firmware": firmware,
        "identical": not missing and not summaries and all(r.identical for r in runs),
    }


def _firmware(folder: Path) -> Any:
    try:
        return json.loads((folder / "summary.json").read_text()).get("firmware")
    except (OSError, ValueError):
        return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "first", type=Path, help="results folder of the reference run (e.g. --firmware python)"
    )
    parser.add_argument("second", type=Path, help="results folder of the other run (e.g. --firmware c)")
    parser.add_argument("--json", action="store_true", help="end with one JSON object")
    args = parser.parse_args(argv)
    try:
        verdict = compare_folders(args.first, args.second)
    except (FileNotFoundError, sqlite3.Error) as exc:
        print(f"compare_firmware: {exc}", file=sys.stderr)
        return 2
    for run in verdict["runs_differing"]:
        print(f"{run['db']}: {run['differing']} samples differ; first: {run['first']}; {run['problems']}")
    for path in verdict["only_in_one"]:
        print(f"{path}: only in one folder")
    for line in verdict["summary_differences"][:100]:
        print(f"summary.json {line}")
    print(f"firmware: {verdict['firmware'][0]} against {verdict['firmware'][1]}")
    print(
        f"{verdict['databases']} run databases, {verdict['samples']} samples, "
        f"{verdict['differing_samples']} differ; summary.json: "
        f"{len(verdict['summary_differences'])} differences apart from its firmware field; "
        + ("identical" if verdict["identical"] else "NOT identical")
    )
    if args.json:
        print(json.dumps(verdict))
    return 0 if verdict["identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
