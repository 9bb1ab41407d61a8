"""A broker that refuses the bench's credentials: the bridge says so and exits 2 after a bounded number of
tries; with the right password it connects. A real mosquitto with a password file."""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import Broker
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
