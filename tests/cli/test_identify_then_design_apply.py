"""docs/design.md's sequence on one board, as a user runs it: ``identify --port``, then ``design MODEL
--apply --port --verify-step 10``, then ``get``. The identification leaves the board idle (its plans end
holding a position, and the download refuses a board that runs a mode); afterwards the board's registers,
read with ``get``, are the design's gains and the calibration it had before."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers.cli import Cli, start_emulator, stop_emulator

pytestmark = pytest.mark.timeout(600)

CALIBRATION = (
    "PWM_DEADZONE",
    "POSITION_KNEE_COMMAND",
    "POSITION_KNEE_PWM",
    "POSITION_DEADBAND",
    "FORCE_PWM_DITHER",
)


def get_raw(cli: Cli, port: str, names: list[str]) -> dict[str, int]:
    done = cli.bench("get", "--port", port, *names, "--raw", "--json")
    assert done.returncode == 0, done.stderr[-2000:]
    return {name.upper(): int(value) for name, value in json.loads(done.stdout)["raw"].items()}


def test_identify_leaves_the_board_idle_and_design_apply_leaves_its_gains_with_the_calibration(
    cli: Cli, tmp_path: Path
) -> None:
    emulator = start_emulator(
        cli, "--boards", "1", "--pty", "--link", str(tmp_path / "pneumo0"), "--speed", "max"
    )
    try:
        port = emulator.port
        out = tmp_path / "ident"
        done = cli.bench("identify", "--model", "position", "--port", port, "--out", str(out), timeout=480)
        assert done.returncode == 0, done.stderr[-2000:]
        assert get_raw(cli, port, ["MODE"]) == {"MODE": 0}  # idle, as the download wants it
        before = get_raw(cli, port, [*CALIBRATION, "POSITION_PC"])
        applied = cli.bench(
            "design", str(out / "model.json"), "--psi", "0.95", "--n", "2",
            "--observer-poles", "0.05,0.04,0.001", "--apply", "--port", port, "--verify-step", "10",
            timeout=480,
        )  # fmt: skip
        assert applied.returncode == 0, applied.stderr[-2000:]
        ours = json.loads((out / "design.json").read_text())["registers_raw"]
        after = get_raw(cli, port, [*ours, *CALIBRATION])
        assert {name: after[name] for name in ours} == ours  # the design's gains, by name
        assert ours["POSITION_PC"] != before["POSITION_PC"]
        assert {name: after[name] for name in CALIBRATION} == {name: before[name] for name in CALIBRATION}
    finally:
        stop_emulator(cli, emulator)
