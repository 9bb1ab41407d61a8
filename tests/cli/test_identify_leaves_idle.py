"""``identify --port`` then ``design --apply --port`` on the same board, as docs/design.md runs them: the
identification leaves the board idle (its plans end holding a position), so the design's download, which
refuses a board that runs a mode, takes it."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import Cli, start_emulator, stop_emulator

pytestmark = pytest.mark.timeout(600)


def test_identify_leaves_the_board_idle_and_design_apply_takes_it(cli: Cli, tmp_path: Path) -> None:
    emulator = start_emulator(
        cli, "--boards", "1", "--pty", "--link", str(tmp_path / "pneumo0"), "--speed", "max"
    )
    try:
        out = tmp_path / "ident"
        done = cli.bench(
            "identify", "--model", "position", "--port", emulator.port, "--out", str(out), timeout=480
        )
        assert done.returncode == 0, done.stderr[-2000:]
        mode = json.loads(cli.bench("get", "--port", emulator.port, "MODE", "--json").stdout)
        assert mode["registers"]["MODE"] in (0, "idle", "IDLE"), mode
        applied = cli.bench(
            "design",
            str(out / "model.json"),
            "--psi",
            "0.95",
            "--n",
            "2",
            "--observer-poles",
            "0.05,0.04,0.001",
            "--apply",
            "--port",
            emulator.port,
        )
        assert applied.returncode == 0, applied.stderr[-2000:]
        assert "applied" in applied.stdout
    finally:
        stop_emulator(cli, emulator)
