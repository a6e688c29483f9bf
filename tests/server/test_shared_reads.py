"""Reads stay fresh across two services on one database (issue 22, 7): a change through service A is
read through service B at once (B caches no answer between commits it cannot see), on PostgreSQL."""

from __future__ import annotations

from tests.support.server_process import ServerProcess, fast_config, unique
import pytest

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)


def test_a_change_through_one_service_is_read_through_the_other(tmp_path, postgres):
    url = postgres.new_database()
    a = ServerProcess(tmp_path / "a" / "data", config=fast_config(tmp_path), extra_args=("--db", url))
    b = ServerProcess(tmp_path / "b" / "data", config=fast_config(tmp_path), extra_args=("--db", url))
    a.start()
    try:
        b.start()
        with a.client() as ca, b.client() as cb:
            f = ca.register_fish(unique("shared"), holding_tank="T1")
            for _ in range(3):  # read (and, before the fix, cached) through B
                assert cb.request("GET", f"/api/fish/{f['id']}")["holding_tank"] == "T1"
            cb.request("GET", "/api/fish")
            ca.request("PATCH", f"/api/fish/{f['id']}", json={"holding_tank": "T2"})
            assert cb.request("GET", f"/api/fish/{f['id']}")["holding_tank"] == "T2"
            assert [x["holding_tank"] for x in cb.request("GET", "/api/fish") if x["id"] == f["id"]] == ["T2"]
    finally:
        a.stop()
        b.stop()
