"""Fixtures of the command tests: the announcement folder and an emulator of the test's own on a pty link
(the helpers, which the tests import, are in tests/helpers/cli.py: a module named ``conftest`` is one of
several, and which one an import finds depends on which folders a pytest call collects)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
from helpers.cli import Cli, RunningEmulator, cli_env, start_emulator, stop_emulator


@pytest.fixture
def cli(tmp_path: Path) -> Cli:
    (tmp_path / "runtime").mkdir()
    return Cli(cli_env(tmp_path / "runtime"), tmp_path)


@pytest.fixture
def emulator(cli: Cli, tmp_path: Path) -> Iterator[RunningEmulator]:
    """Two boards on a pty link, real time (as a board on a USB-UART)."""
    running = start_emulator(
        cli, "--boards", "2", "--pty", "--link", str(tmp_path / "pneumo0"), "--seed", "1"
    )
    yield running
    stop_emulator(cli, running)
