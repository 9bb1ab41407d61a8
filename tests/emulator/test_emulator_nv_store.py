"""``pneumo-emulator --nv-store FILE``: the boards' stores outlive the process in FILE (a save in one emulator
is what the next one on the file comes up with); without the flag every emulator comes up commissioned,
whatever an earlier one saved; a FILE that is not a store file is refused (exit 2) and left as it is."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from helpers.processes import ENV, emulator_process

from bench.sync import SyncBoardClient
from protocol.constants import NvCommand, NvStatus

NAMES = ["PWM_DEADZONE", "POSITION_KNEE_PWM", "NV_SAVES", "NV_STATUS"]


def read(url: str) -> dict[str, int]:
    with SyncBoardClient(url) as board:
        return board.read_raw(0x10, NAMES)


def save(url: str, values: dict[str, int]) -> None:
    with SyncBoardClient(url) as board:
        board.write_raw(0x10, {**values, "NV_COMMAND": int(NvCommand.SAVE)})


@pytest.mark.parametrize("firmware", ["python", "c"])
def test_a_save_outlives_the_emulator_in_the_file_and_only_there(tmp_path: Path, firmware: str) -> None:
    store = tmp_path / "boards.nv.json"
    flags = ("--nv-store", str(store), "--firmware", firmware)
    with emulator_process(flags) as info:
        commissioned = read(info["pty"])
        assert commissioned["NV_STATUS"] == NvStatus.LOADED and commissioned["NV_SAVES"] == 1
        save(info["pty"], {"POSITION_KNEE_PWM": commissioned["POSITION_KNEE_PWM"] + 3})
    assert json.loads(store.read_text())["boards"].keys() == {"0x10"}
    with emulator_process(flags) as info:  # a power cycle on the same file
        again = read(info["pty"])
    assert again["POSITION_KNEE_PWM"] == commissioned["POSITION_KNEE_PWM"] + 3 and again["NV_SAVES"] == 2
    with emulator_process(("--firmware", firmware)) as info:  # no file: in memory, commissioned
        assert read(info["pty"]) == commissioned


def test_a_file_that_is_not_a_store_is_refused_and_left_alone(tmp_path: Path) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    done = subprocess.run(
        [sys.executable, "-m", "emulator", "--json", "--nv-store", str(bad)],
        capture_output=True, text=True, env=ENV, timeout=60, check=False,
    )  # fmt: skip
    assert done.returncode == 2 and "--nv-store" in done.stderr and "not a store file" in done.stderr
    assert bad.read_text() == '{"format": "something else"}'
