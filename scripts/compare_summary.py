"""Compare two campaign ``summary.json`` files, ignoring what names a place or a moment.

Keys that hold a path (``file``, the run databases under ``runs``, anything ending in ``_path``/``_dir``)
or a timestamp (``created``, ``started``, ``finished``, ``*_at``, ``*_utc``) are left out; every other
value must be equal (floats exactly: the check is for behaviour that must not change at all).

Usage: ``python3 scripts/compare_summary.py A/summary.json B/summary.json`` (exit 0: identical).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

IGNORED_KEYS = {"file", "runs", "created", "started", "finished", "timestamp", "out", "results_dir"}
IGNORED_SUFFIXES = ("_path", "_dir", "_at", "_utc", "_time_iso")


def _ignored(key: str) -> bool:
    return key in IGNORED_KEYS or key.endswith(IGNORED_SUFFIXES)


def differences(a: Any, b: Any, where: str = "") -> list[str]:
    """Every place where ``a`` and ``b`` differ (ignored keys left out), as 'path: a != b' lines."""
    if isinstance(a, dict) and isinstance(b, dict):
        out: list[str] = []
        for key in sorted(set(a) | set(b)):
            if _ignored(key):
                continue
            if key not in a or key not in b:
                out.append(f"{where}.{key}: only in {'b' if key not in a else 'a'}")
                continue
            out.extend(differences(a[key], b[key], f"{where}.{key}"))
        return out
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f"{where}: {len(a)} items != {len(b)} items"]
        pairs = enumerate(zip(a, b, strict=True))
        return [d for i, (x, y) in pairs for d in differences(x, y, f"{where}[{i}]")]
    return [] if a == b else [f"{where}: {a!r} != {b!r}"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", type=Path)
    parser.add_argument("b", type=Path)
    args = parser.parse_args(argv)
    a = json.loads(args.a.read_text(encoding="utf-8"))
    b = json.loads(args.b.read_text(encoding="utf-8"))
    found = differences(a, b)
    for line in found:
        print(line)
    print("identical (paths and timestamps ignored)" if not found else f"{len(found)} differences")
    return 0 if not found else 1


if __name__ == "__main__":
    sys.exit(main())
