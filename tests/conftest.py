"""Shared by all the tests: the ``--wheel`` option that runs tests/package/test_wheel.py (the built wheel,
installed outside the checkout), and the check that every test starting a process the suite waits on is
marked ``integration``.

The tests mirror the code: tests/controller/, tests/server/, tests/web/ (the panel), tests/package/ (the
repository as a whole), tests/benchmarks/; the helpers they share are tests/support/. Each folder's
conftest.py holds its fixtures. Markers (pyproject.toml): ``integration`` starts a real service process,
headless Chromium, PostgreSQL or a Dask cluster (``-m "not integration"`` runs the unit tests alone);
``browser`` drives Chromium; ``slow`` takes more than about half a minute on its own; ``wheel`` needs
``--wheel``. docs/architecture.md "Tests" says how to run them (in parallel: ``-n``, pytest-xdist).
"""

from __future__ import annotations

import sys

import pytest

# A test that asks for one of these fixtures starts a service, a browser or PostgreSQL.
INTEGRATION_FIXTURES = {"server", "client", "browser", "pages", "postgres", "panel_service"}
# A module that holds one of these names starts such processes itself.
INTEGRATION_NAMES = {"ServerProcess", "PanelServer", "chromium", "sync_playwright", "PostgresCluster"}


def pytest_addoption(parser):
    parser.addoption("--wheel", action="store_true",
                     help="also build the wheel, install it in a fresh venv and smoke-test it (slow; scripts/test does)")


def unmarked_integration(item) -> bool:
    if item.get_closest_marker("integration") is not None:
        return False
    module = getattr(item, "module", None)
    names = set(vars(module)) if module is not None else set()
    return bool(INTEGRATION_FIXTURES & set(getattr(item, "fixturenames", ()))) or bool(INTEGRATION_NAMES & names)


def module_of(item) -> str:
    return item.nodeid.split("::")[0]


def pytest_collection_modifyitems(config, items):
    unmarked = sorted({module_of(item) for item in items if unmarked_integration(item)})
    if unmarked:
        raise pytest.UsageError("these test modules start a service, a browser or PostgreSQL but are not marked "
                                "integration (add `pytestmark = pytest.mark.integration`): " + ", ".join(unmarked))
    # The modules with a slow test first, each module's tests kept together (its module-scoped service is
    # started once): under pytest-xdist (scripts/test: -n, --dist loadfile) the longest modules then start
    # at once instead of last, when the other workers would wait for them.
    # The browser modules come together, in the middle (the slow ones last among the slow, the others first
    # among the rest): a test process closes its shared Chromium before any other test (pytest_runtest_setup
    # below), so each change between the two costs a launch (about 3 s of CPU with its GPU process); a worker
    # then changes about twice, where modules in any order made it launch 15 times in a run.
    slow = {module_of(item) for item in items
            if item.get_closest_marker("slow") is not None
            or (item.get_closest_marker("wheel") is not None and config.getoption("--wheel"))}
    browser = {module_of(item) for item in items if item.get_closest_marker("browser") is not None}

    place = {(True, False): 0, (True, True): 1, (False, True): 2, (False, False): 3}  # (slow, browser) -> order
    items.sort(key=lambda item: place[module_of(item) in slow, module_of(item) in browser])
    if config.getoption("--wheel"):
        return
    skip = pytest.mark.skip(reason="builds and installs the wheel: run with --wheel (scripts/test does)")
    for item in items:
        if "wheel" in item.keywords:
            item.add_marker(skip)


def pytest_runtest_setup(item):
    """Playwright's sync API keeps an asyncio loop running in this thread while the shared Chromium is open
    (tests/support/panel_browser.py), so ``asyncio.run`` fails in it: a test not marked ``browser`` gets
    the shared Chromium closed first (the browser modules come one after another, and share one launch)."""
    if item.get_closest_marker("browser") is None:
        browser = sys.modules.get("tests.support.panel_browser")
        if browser is not None:
            browser.close_shared_chromium()


def pytest_sessionfinish(session):
    """Close this test process's shared Chromium (tests/support/panel_browser.py), if a test started it."""
    browser = sys.modules.get("tests.support.panel_browser")
    if browser is not None:
        browser.close_shared_chromium()
