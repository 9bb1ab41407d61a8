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
