"""Fixtures of the panel's tests (all integration): Debian's headless Chromium (one per test process,
shared by the modules; each test's pages in browser contexts of their own) and pages that record JavaScript errors (tests/support/panel_browser.py). Each module starts its own service
(a ``server`` fixture of its own: the tanks, the speed and the viewer it needs)."""

from __future__ import annotations

import pytest


@pytest.fixture(scope="module")
def browser():
    """Debian's headless Chromium for a test module of the panel: the test process's shared one, the contexts
    the module opened closed at its end (tests/support/panel_browser.py, imported here only when a browser test
    asks, so that importing it skips just those modules where Chromium is missing)."""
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
