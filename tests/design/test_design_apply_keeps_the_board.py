"""``pneumo-bench design MODEL --apply --port P --verify-step 10`` as a user runs it, on a commissioned
emulator: the verify runs run on the gains the board had and on the design's, and afterwards the board's
registers, read back by name, are the design's gains and the calibration it had before, also after a reset
(the gains were saved in its non-volatile store)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from helpers.processes import ENV, bench_argv, emulator_process
from paper_design_data import POSITION_A, POSITION_B, TS_S

from bench.identify.model_file import ModelFile
from bench.sync import SyncBoardClient
from bench.workflows.model_files import save_model
from protocol.constants import FIXTURE_ADDRESS, NvStatus
from protocol.registers import by_name

pytestmark = pytest.mark.timeout(300)

CALIBRATION = (
    "PWM_DEADZONE",
    "POSITION_KNEE_COMMAND",
    "POSITION_KNEE_PWM",
    "POSITION_DEADBAND",
    "FORCE_PWM_DITHER",
)
BANK = [f"POSITION_{n}" for n in ("A1", "A2", "A3", "C1", "C2", "C3", "KC1", "KC2", "KC3", "PC", "KOB1",
                                  "KOB2", "KOB3", "PSI", "N")] + ["CONTROL_LAW"]  # fmt: skip


def read(url: str, names: list[str]) -> dict[str, int]:
    with SyncBoardClient(url) as board:
        values: dict[str, int] = {}
        for i in range(0, len(names), 11):
            values.update(board.read_raw(0x10, names[i : i + 11]))
        return values


def test_design_apply_verifies_the_designs_gains_and_leaves_them_with_the_calibration(tmp_path: Path) -> None:
    model = ModelFile(na=3, nb=3, nk=1, a=POSITION_A, b=POSITION_B, ts=TS_S, fit_pct=100.0, fpe=0.0,
                      output="position_mm")  # fmt: skip
    path = save_model(tmp_path / "model.json", model)
    with emulator_process() as info:
        url = info["pty"]
        before = read(url, [*CALIBRATION, *BANK, "NV_SAVES"])
        assert before["PWM_DEADZONE"] > 0 and before["POSITION_KNEE_PWM"] > 0  # commissioned, not factory
        argv = bench_argv(
            "design", str(path), "--psi", "0.9", "--n", "2", "--observer-poles", "0.05,0.04,0.001",
            "--apply", "--port", url, "--verify-step", "10", "--out", str(tmp_path),
        )  # fmt: skip
        done = subprocess.run(argv, capture_output=True, text=True, env=ENV, timeout=240, check=False)
        assert done.returncode == 0, done.stderr
        body = json.loads((tmp_path / "design.json").read_text())
        ours = body["registers_raw"]
        after = read(url, [*CALIBRATION, *BANK, "NV_SAVES", "NV_STATUS"])
        # the board holds the design's gains (by name), and the calibration it had
        assert {n: after[n] for n in ours} == ours
        assert ours["POSITION_PC"] != before["POSITION_PC"]
        assert {n: after[n] for n in CALIBRATION} == {n: before[n] for n in CALIBRATION}
        assert after["NV_SAVES"] == before["NV_SAVES"] + 1 and after["NV_STATUS"] == NvStatus.LOADED
        # the two verify runs ran on the two banks, and they differ
        pc = by_name("POSITION_PC")
        verify = body["verify_step"]
        assert verify["before"]["POSITION_PC"] == pytest.approx(before["POSITION_PC"] * pc.scale)
        assert verify["after"]["POSITION_PC"] == pytest.approx(ours["POSITION_PC"] * pc.scale)
        assert verify["before"]["rise_s"] != verify["after"]["rise_s"]
        assert "saved in its non-volatile store" in done.stdout
        # a reset (the fixture's, as before every run) keeps them: they were saved
        with SyncBoardClient(url) as board:
            board.write(FIXTURE_ADDRESS, {"RESET": 1})
        reset = read(url, [*CALIBRATION, *BANK])
        assert {n: reset[n] for n in ours} == ours
        assert {n: reset[n] for n in CALIBRATION} == {n: before[n] for n in CALIBRATION}
