"""Compare two campaign ``summary.json`` files figure by figure, ignoring what names a place.

Every value must be equal (floats exactly: the check is for refactorings that must not change behaviour),
except values under the keys ``db``, ``file`` and ``sha256`` and strings that are absolute paths. The runs'
own figures are compared too.

Usage: ``python3 scripts/compare_summary.py A/summary.json B/summary.json`` (exit 0: identical, 1: not).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

IGNORED_KEYS = frozenset({"db", "file", "sha256"})


def differences(old: Any, new: Any, where: str = "", ignored: frozenset[str] = IGNORED_KEYS) -> list[str]:
    """Where ``old`` and ``new`` differ (``/key[index]`` paths), ignoring places and the ``ignored`` keys."""
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for key in sorted(set(old) | set(new)):
            if key in ignored:
                continue
            if key not in old or key not in new:
                out.append(f"{where}/{key}: only in {'the second' if key not in old else 'the first'}")
            else:
                out += differences(old[key], new[key], f"{where}/{key}", ignored)
        return out
    if isinstance(old, list) and isinstance(new, list):
        out = [f"{where}: {len(old)} items against {len(new)}"] if len(old) != len(new) else []
        for index, (a, b) in enumerate(zip(old, new, strict=False)):
            out += differences(a, b, f"{where}[{index}]", ignored)
        return out
    if isinstance(old, str) and isinstance(new, str) and old.startswith("/") and new.startswith("/"):
        return []
    return [] if old == new else [f"{where}: {old!r} != {new!r}"]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("first", type=Path)
    parser.add_argument("second", type=Path)
    args = parser.parse_args(argv)
    found = differences(json.loads(args.first.read_text()), json.loads(args.second.read_text()))
    for line in found[:100]:
        print(line)
    print("identical" if not found else f"{len(found)} differences")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
