"""Every bus test runs twice: against the Python bridge and boards, and against the C ones."""

from __future__ import annotations

import functools
from typing import Any

import pytest

from emulator import assembly
from emulator.assembly import FIRMWARES


@pytest.fixture(autouse=True, params=FIRMWARES)
def firmware(request: pytest.FixtureRequest, monkeypatch: pytest.MonkeyPatch) -> str:
    """The firmware the test's ``build_bridge`` calls build (``--firmware`` of the emulator)."""
    name: str = request.param
    build: Any = functools.partial(assembly.build_bridge, firmware=name)
    monkeypatch.setattr(request.module, "build_bridge", build, raising=False)
    return name
