"""Fixtures of the service's tests: one real service per test module (tests/support/server_process.py)
and a throw-away PostgreSQL server per test process (tests/support/postgres_cluster.py)."""

from __future__ import annotations

import pytest

from tests.support.server_process import ServerProcess, fast_config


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
    """A throw-away PostgreSQL server for the whole session (one per xdist worker: its own folder and free
    port); the tests that use it are skipped, with the reason, only where the server or psycopg cannot be
    installed."""
    from tests.support import postgres_cluster

    why = postgres_cluster.unavailable()
    if why is not None:
        pytest.skip(f"PostgreSQL: {why}")
    cluster = postgres_cluster.PostgresCluster.start()
    yield cluster
    cluster.stop()
