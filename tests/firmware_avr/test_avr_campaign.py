"""The AVR image behind the bench, used as a user uses it: ``pneumo-emulator --firmware avr`` on a pty
driven by ``pneumo-bench set`` and ``info``, and ``pneumo-bench campaign run --firmware avr`` of a short
campaign, whose summary.json is the Python firmware's but for its firmware field (the whole paper
campaign: scripts/firmware_campaign.py)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from tests.firmware_c.test_cfw_emulator import _configuration, _env, _session

REPO = Path(__file__).resolve().parents[2]

SHORT = """
[campaign]
name = "avr-short"
seed = 2
telemetry_period_ticks = 1
[columns.experiment]
plant = "nonlinear"
registers = { POSITION_DEADBAND = 0.05, FORCE_PWM_DITHER = 1 }
[device]
CONTROL_LAW = "offset_free"
WATCHDOG_MS = 500
[[experiment]]
name = "pstep"
kind = "position_step"
start_mm = 100.0
target_mm = 140.0
pre_s = 0.5
duration_s = 2.0
settle_s = 0.5
[[experiment]]
name = "fstep"
kind = "force_step"
clamp_mm = 100.0
target_n = 60.0
pre_s = 0.5
duration_s = 1.5
settle_s = 0.5
"""


def test_bench_commands_over_a_pty_against_the_avr_image() -> None:
    written, state, log = _session("avr")
    assert any("ATmega328P image" in line for line in log), log
    assert written["registers"]["POSITION_SETPOINT"] == 120.0
    assert [b["mode"] for b in state["boards"]] == ["idle", "idle"]
    python_written, python_state, _ = _session("python")
    assert written == python_written
    assert _configuration(state) == _configuration(python_state)


def test_a_campaign_on_the_avr_image_gives_the_python_firmware_s_summary(tmp_path: Path) -> None:
    # the docs' comparison script, on a short campaign: pneumo-bench campaign run FILE --firmware F
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    result = subprocess.run(
        [
            sys.executable,
            str(REPO / "scripts" / "firmware_campaign.py"),
            "--campaign",
            str(path),
            "--firmware",
            "avr",
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=900,
        env=_env(),
        check=False,
    )
    assert result.returncode == 0, result.stdout[-3000:] + result.stderr[-3000:]
    report = json.loads(result.stdout.splitlines()[-1])["firmwares"]
    assert report["avr"] == {**report["avr"], "summary_equals_python": True, "failures": 0, "runs_done": 2}
    for firmware in ("python", "avr"):
        summary = json.loads((tmp_path / "out" / firmware / "summary.json").read_text())
        assert summary["campaign"]["firmware"] == firmware
        assert json.loads((tmp_path / "out" / firmware / "campaign.json").read_text())["firmware"] == firmware


def test_an_unknown_firmware_is_refused_before_anything_runs(tmp_path: Path) -> None:
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "bench",
            "campaign",
            "run",
            str(path),
            "--firmware",
            "z80",
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=_env(),
        check=False,
    )
    assert result.returncode == 2
    assert "python, c, avr" in result.stderr and "z80" in result.stderr
    assert not (tmp_path / "out").exists()
