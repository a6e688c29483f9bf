"""Fixtures shared by the service tests: one real service per test module (tests/server_process.py)."""

from __future__ import annotations

import pytest

from tests.server_process import ServerProcess, fast_config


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
