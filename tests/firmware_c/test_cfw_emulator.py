"""The C firmware end to end: ``pneumo-emulator --firmware c`` on a pty, driven by the bench's own commands
(``pneumo-bench set`` and ``info`` over ``--port``), gives what the Python firmware gives."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest

from emulator.assembly import build_bridge
from emulator.config import FIRMWARE_ENV, ConfigError, resolve_config

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 120


def _env(**extra: str) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != FIRMWARE_ENV}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    env.update(extra)
    return env


@contextmanager
def emulator(*args: str, env: dict[str, str] | None = None) -> Iterator[tuple[dict[str, Any], list[str]]]:
    """``python -m emulator --pty --json --speed max --seed 3 ARGS``; yields its JSON line and, after it
    stopped, its stderr lines (in the list yielded)."""
    process = subprocess.Popen(
        [sys.executable, "-m", "emulator", "--pty", "--json", "--speed", "max", "--seed", "3", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env or _env(),
    )
    stderr: list[str] = []
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert line, f"the emulator did not start: {process.communicate(timeout=TIMEOUT_S)[1]}"
        yield json.loads(line), stderr
    finally:
        process.terminate()
        _, err = process.communicate(timeout=TIMEOUT_S)
        stderr.extend(err.splitlines())
        assert process.returncode == 0, err


def bench_lines(*args: str) -> list[dict[str, Any]]:
    """``pneumo-bench ARGS --json``: its JSON lines."""
    result = subprocess.run(
        [sys.executable, "-m", "bench", *args, "--json"],
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        env=_env(),
        check=False,
    )
    assert result.returncode == 0, result.stderr
    return [json.loads(line) for line in result.stdout.splitlines() if line.strip()]


def _session(firmware: str) -> tuple[dict[str, Any], dict[str, Any], list[str]]:
    """``set`` holding board 0x11 in position mode for a moment (its first line: the registers read back,
    taken before the rod moves), then ``info`` on both boards (idle again: set let go of 0x11)."""
    with emulator("--firmware", firmware, "--boards", "2") as (info, stderr):
        port = info["url"]
        lines = bench_lines("set", "--port", port, "--board", "0x11", "--mode", "position",
                            "--setpoint-mm", "120", "--watchdog-ms", "0", "--for", "0.3")  # fmt: skip
        (state,) = bench_lines("info", "--port", port, "--board", "0x10", "--board", "0x11")
    assert any("state" in line for line in lines[1:]), lines  # the live state while it held the board
    return lines[0], state, stderr


def test_bench_commands_over_a_pty_against_the_c_firmware_give_the_python_firmware_s_answers() -> None:
    c_written, c_state, c_log = _session("c")
    assert any("run the C firmware" in line for line in c_log), c_log
    assert c_written["registers"]["MODE"] == "position"
    assert c_written["registers"]["POSITION_SETPOINT"] == 120.0
    assert [b["address"] for b in c_state["boards"]] == ["0x10", "0x11"]
    assert [b["mode"] for b in c_state["boards"]] == ["idle", "idle"]
    python_written, python_state, python_log = _session("python")
    assert any("run the Python firmware" in line for line in python_log)
    assert c_written == python_written
    assert _configuration(c_state) == _configuration(python_state)


MEASURED = {
    "boards": ("position_mm", "force_n", "pwm", "status", "max_tick_lateness_us"),
    "bridge": ("tick", "frames_in", "frames_out"),
}
"""What ``info`` reads that depends on how many ticks and frames the wall-timed ``set --for`` took."""


def _configuration(state: dict[str, Any]) -> dict[str, Any]:
    """``info``'s answer without the ports (two ptys, two observer endpoints: ``info`` reads as an observer)
    and the measurements (MEASURED)."""
    boards = [{k: v for k, v in b.items() if k not in MEASURED["boards"]} for b in state["boards"]]
    bridge = {k: v for k, v in state["bridge"].items() if k not in MEASURED["bridge"]}
    ports = ("port", "observed_at")
    return {**{k: v for k, v in state.items() if k not in ports}, "boards": boards, "bridge": bridge}


def test_the_firmware_comes_from_the_flag_the_file_or_the_environment(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv(FIRMWARE_ENV, raising=False)
    assert resolve_config({}).firmware == "python"
    assert resolve_config({"firmware": ("c", "--firmware")}).firmware == "c"
    monkeypatch.setenv(FIRMWARE_ENV, "c")
    assert resolve_config({}).firmware == "c"  # what a campaign's built-in emulator inherits
    assert resolve_config({"firmware": ("python", "--firmware")}).firmware == "python"
    with pytest.raises(ConfigError, match=r"--firmware.*python, c"):
        resolve_config({"firmware": ("rust", "--firmware")})
    monkeypatch.setenv(FIRMWARE_ENV, "fortran")
    with pytest.raises(ConfigError, match=FIRMWARE_ENV):
        resolve_config({})


def test_the_c_bus_has_c_boards_behind_a_c_bridge() -> None:
    bridge = build_bridge(2, None, "linear", 0, firmware="c")
    assert type(bridge).__name__ == "CBridge"
    assert {type(board).__name__ for board in bridge.boards.values()} == {"CBoard"}
    with pytest.raises(ValueError, match="firmware"):
        build_bridge(1, None, "linear", 0, firmware="asm")
