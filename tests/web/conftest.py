"""Fixtures of the panel's tests (all integration): Debian's headless Chromium for one test module and
pages that record JavaScript errors (tests/support/panel_browser.py). Each module starts its own service
(a ``server`` fixture of its own: the tanks, the speed and the viewer it needs)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def browser():
    """Debian's headless Chromium for one test module of the panel (tests/support/panel_browser.py, imported
    here only when a browser test asks, so that importing it skips just those modules where Chromium is missing)."""
    from tests.support.panel_browser import chromium

    with chromium() as b:
        yield b


@pytest.fixture
def pages(browser, request):
    """Pages that record JavaScript errors and leave a screenshot in test-artifacts/ when the test fails."""
    from tests.support.panel_browser import Pages

    p = Pages(browser, request)
    yield p
    p.close()
