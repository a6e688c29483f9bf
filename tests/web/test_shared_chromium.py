"""The test process's shared Chromium (tests/support/panel_browser.py) and the tests after it: Playwright's
sync API keeps an asyncio loop running in the test thread while it is open, so tests/conftest.py closes it
before a test that is not marked ``browser``; a page opened after that gets a Chromium again."""

from __future__ import annotations

import asyncio

import pytest

from tests.support import panel_browser

pytestmark = pytest.mark.integration  # starts Chromium


@pytest.mark.browser
def test_a_browser_test_leaves_the_shared_chromium_open(pages):
    pg = pages.new()
    pg.set_content("<p id='x'>open</p>")
    assert pg.inner_text("#x") == "open"
    assert panel_browser._shared is not None and panel_browser._shared[1].is_connected()


def test_a_test_that_is_not_a_browsers_runs_asyncio_after_it():
    async def answer() -> int:
        await asyncio.sleep(0)
        return 42

    assert panel_browser._shared is None  # closed before this test
    assert asyncio.run(answer()) == 42


@pytest.mark.browser
def test_pages_after_it_get_a_chromium_again(pages):
    pg = pages.new()
    pg.set_content("<p id='x'>again</p>")
    assert pg.inner_text("#x") == "again"
