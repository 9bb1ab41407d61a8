"""No dead code in protocol/, emulator/ and bench/: vulture (the ``test`` extra) finds nothing the tests,
benchmarks and scripts do not use either, beyond its reviewed whitelist (tests/vulture_whitelist.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PRODUCT = ("protocol", "emulator", "bench")
USERS = ("tests", "benchmarks", "scripts")
WHITELIST = "tests/vulture_whitelist.py"


def test_vulture_finds_no_dead_code() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "vulture", *PRODUCT, *USERS, WHITELIST, "--min-confidence", "60"],
        cwd=ROOT, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode in (0, 3), done.stderr  # 3: vulture found something (checked below)
    dead = [line for line in done.stdout.splitlines() if line.startswith(tuple(f"{p}/" for p in PRODUCT))]
    assert dead == []


def test_the_check_sees_dead_code(tmp_path: Path) -> None:
    module = tmp_path / "bench" / "leftover.py"
    module.parent.mkdir()
    module.write_text("def never_called() -> int:\n    return 1\n")
    done = subprocess.run(
        [sys.executable, "-m", "vulture", "bench", "--min-confidence", "60"],
        cwd=tmp_path, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert "leftover.py:1: unused function 'never_called'" in done.stdout
