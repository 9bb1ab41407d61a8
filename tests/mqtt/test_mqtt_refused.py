"""A broker that refuses the bench's credentials: the bridge says so and exits 2 after a bounded number of
tries; with the right password it connects. A real mosquitto with a password file."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.broker import Broker
from helpers.processes import ENV


@pytest.fixture
def locked_broker(tmp_path: Path):
    broker = Broker(tmp_path, users={"lab": "right-password"})
    broker.start()
    try:
        yield broker
    finally:
        broker.stop()


def _bridge(url: str, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "bench", "bridge", "--mqtt", url, *extra],
        capture_output=True,
        text=True,
        env=ENV,
        timeout=120,
    )


def test_a_wrong_password_is_an_error_after_a_few_tries(locked_broker: Broker) -> None:
    t0 = time.monotonic()
    done = _bridge(f"mqtt://lab:wrong@127.0.0.1:{locked_broker.port}")
    assert done.returncode == 2, done.stderr
    assert "refused the connection 3 times" in done.stderr and "password" in done.stderr
    assert time.monotonic() - t0 < 60  # bounded: it does not retry for ever
    assert "wrong" not in done.stderr  # the password never shows


def test_the_right_password_connects(locked_broker: Broker) -> None:
    done = _bridge(f"mqtt://lab:right-password@127.0.0.1:{locked_broker.port}", "--duration", "0.5", "--json")
    assert done.returncode == 0, done.stderr


def test_a_campaign_stops_early_with_exit_2_when_the_broker_refuses_it(
    locked_broker: Broker, tmp_path: Path
) -> None:
    campaign = tmp_path / "long.toml"
    campaign.write_text(
        '[campaign]\nname = "long"\n[columns.simulation]\nplant = "linear"\n'
        "registers = { FORCE_LIMIT = 0 }\n[device]\nWATCHDOG_MS = 500\n"
        '[[experiment]]\nname = "pstep"\nkind = "position_step"\nstart_mm = 100.0\ntarget_mm = 120.0\n'
        "pre_s = 0.5\nduration_s = 5.0\nsettle_s = 0.5\nrepeats = 100\n"
    )
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "bench", "campaign", "run", str(campaign), "--out", str(out),
         "--mqtt", f"mqtt://lab:wrong@127.0.0.1:{locked_broker.port}"],
        capture_output=True, text=True, env=ENV, timeout=300, cwd=tmp_path,
    )  # fmt: skip
    assert done.returncode == 2, done.stderr[-2000:]
    assert "--mqtt: MQTT broker" in done.stderr and "refused the connection 3 times" in done.stderr
    assert "wrong" not in done.stderr
    runs = sorted((out / "runs").rglob("*.db"))
    assert len(runs) < 10  # it stopped within seconds, not after the 100 runs
    if runs:  # the folder stays resumable, and the message says how
        assert (out / "campaign.json").is_file() and "campaign resume" in done.stderr
    else:  # nothing recorded: no folder left to refuse the same command, and the message says so
        assert not out.exists() and "run the same command again" in done.stderr
    assert not (out / "report.md").exists()
