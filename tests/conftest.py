"""Shared by the tests: the service fixtures (one real service per test module, tests/server_process.py)
and the ``--wheel`` option that runs tests/test_wheel.py (the built wheel, installed outside the checkout)."""

from __future__ import annotations

import pytest

from tests.server_process import ServerProcess, fast_config


def pytest_addoption(parser):
    parser.addoption("--wheel", action="store_true",
                     help="also build the wheel, install it in a fresh venv and smoke-test it (slow; scripts/test does)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--wheel"):
        return
    skip = pytest.mark.skip(reason="builds and installs the wheel: run with --wheel (scripts/test does, after the suite)")
    for item in items:
        if "wheel" in item.keywords:
            item.add_marker(skip)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """One service per test module: simulated tank at high speed, short timeline."""
    folder = tmp_path_factory.mktemp("service")
    with ServerProcess(folder / "data", config=fast_config(folder)) as srv:
        yield srv


@pytest.fixture(scope="module")
def client(server):
    """A headless client of the module's service."""
    with server.client() as c:
        yield c


@pytest.fixture(scope="session")
def postgres():
    """A throw-away PostgreSQL server for the whole session (tests/postgres_cluster.py); the tests that use
    it are skipped, with the reason, only where the server or psycopg cannot be installed."""
    from tests import postgres_cluster

    why = postgres_cluster.unavailable()
    if why is not None:
        pytest.skip(f"PostgreSQL: {why}")
    cluster = postgres_cluster.PostgresCluster.start()
    yield cluster
    cluster.stop()


@pytest.fixture(scope="module")
def browser():
    """Debian's headless Chromium for one test module of the panel (tests/panel_browser.py, imported here
    only when a browser test asks, so that importing it skips just those modules where Chromium is missing)."""
    from tests.panel_browser import chromium

    with chromium() as b:
        yield b


@pytest.fixture
def pages(browser, request):
    """Pages that record JavaScript errors and leave a screenshot in test-artifacts/ when the test fails."""
    from tests.panel_browser import Pages

    p = Pages(browser, request)
    yield p
    p.close()
