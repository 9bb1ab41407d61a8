"""The README's interim main job: python3 -m protocol.selfcheck."""

from __future__ import annotations

import subprocess
import sys

import pytest

from protocol import selfcheck
from protocol.vectors import VECTORS, TestVector


def test_selfcheck_passes_and_prints_a_summary() -> None:
    result = subprocess.run(
        [sys.executable, "-m", "protocol.selfcheck"], capture_output=True, text=True, check=False
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "all checks passed" in result.stdout
    assert result.stdout.count("[ok]") == len(selfcheck.CHECKS)


def test_selfcheck_fails_on_a_wrong_vector(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    wire = bytearray(VECTORS[0].wire)
    wire[-2] ^= 0x01  # the CRC's last byte: the message no longer matches its bytes
    bad = TestVector("broken", VECTORS[0].message, wire.hex())
    monkeypatch.setattr(selfcheck, "VECTORS", (*VECTORS, bad))
    assert selfcheck.main([]) == 1
    out = capsys.readouterr().out
    assert "[FAIL]" in out and "vector broken" in out
