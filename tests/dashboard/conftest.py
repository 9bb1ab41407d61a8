"""One headless Chromium for the browser tests, which all live in test_dashboard_browser.py.

Playwright's sync API keeps an event loop running in the main thread for as long as it is open, and the
asyncio tests of the other modules cannot run beside it: the browser is opened once for that module and
closed after it.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import pytest
from dashboard_browser import launched


@pytest.fixture(scope="module")
def chromium() -> Iterator[Any]:
    with launched() as browser:
        yield browser


@pytest.fixture(autouse=True)
def own_token_file(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """The dashboard keeps its token in ~/.config (XDG_CONFIG_HOME): each test in a folder of its own, so
    no test reads or writes the user's."""
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path_factory.mktemp("config")))
