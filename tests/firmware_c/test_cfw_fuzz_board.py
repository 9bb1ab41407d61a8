"""A short fuzz of the board, its I2C slave and the bridge in the sanitized build (firmware/tests/
fuzz_board.c; the 10^6-input runs are benchmarks/bench_firmware.py)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from emulator.cfirmware import build, fuzz


def _counts(output: str) -> dict[str, int]:
    return {k: int(v) for k, v in (line.split() for line in output.splitlines() if len(line.split()) == 2)}


def test_standalone_scripts_reach_every_layer_and_break_nothing() -> None:
    run = fuzz.run_standalone(3_000, seed=5, harness="board")
    assert run.crashes == 0, run.output
    assert run.inputs == 3_000
    counts = _counts(run.output)
    # the scripts get past the checks: answers built, frames sent to the host, periods run, writes applied
    for what in ("answers", "frames", "ticks", "writes_accepted"):
        assert counts[what] > 100, (what, counts)


def test_libfuzzer_survives_the_board_scripts(tmp_path: Path) -> None:
    corpus = fuzz.seed_corpus(tmp_path / "corpus", [bytes(range(256)), bytes(range(255, -1, -1)) * 2])
    run = fuzz.run_libfuzzer(20_000, corpus, seed=3, harness="board")
    assert run.crashes == 0, run.output
    assert run.inputs == 20_000


def test_a_bug_in_the_i2c_slave_is_found(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # A mutant whose CHECK/APPLY takes one pair more than its list holds: the fuzz must report it.
    root = tmp_path / "firmware"
    shutil.copytree(build.firmware_dir(), root)
    slave = root / "src" / "pn_board_i2c.c"
    text = slave.read_text()
    assert "count > PNEUMO_I2C_MAX_PAIRS ||" in text
    slave.write_text(text.replace("count > PNEUMO_I2C_MAX_PAIRS ||", "count > PNEUMO_I2C_MAX_PAIRS + 1u ||"))
    monkeypatch.setenv(build.FIRMWARE_ENV, str(root))
    monkeypatch.setenv(build.CACHE_ENV, str(tmp_path / "cache"))
    run = fuzz.run_standalone(5_000, seed=5, harness="board")
    assert run.crashes == 1
    assert "out of bounds" in run.output or "overflow" in run.output
