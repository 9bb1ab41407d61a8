"""Fixtures of the C firmware tests: the host build of firmware/ (compiled once per source hash)."""

from __future__ import annotations

import ctypes

import pytest

from emulator.cfirmware import codec


@pytest.fixture(scope="session")
def clib() -> ctypes.CDLL:
    """The host shared library of the C firmware, with its ctypes signatures declared."""
    return codec.library()
