"""The service's caches stay bounded under many distinct requests (issue 22, defect 8), through a real
service and GET /api/health/memory: the GET response cache keeps only answers of the current data
version and at most its byte budget (it used to keep up to 512 answers of any age, each as large as
the fish list), and the results cache at most MAX_RESULTS experiments' results. The C allocator: at
most ARENAS malloc arenas whatever the threads (glibc's default is 8 per core, and the freed pages each
one keeps were most of the growth under Schemathesis), and freed pages given back after requests."""

from __future__ import annotations

import time
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from server.cache import MAX_BYTES, MAX_ENTRY_BYTES
from server.malloc_arenas import ARENAS, TRIM_EVERY_S
from server.experiment_results import MAX_RESULTS
from tests.support.server_process import ServerProcess, fast_config, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

NOTES = "n" * 2000  # the longest notes a fish may have: a large fish list


def _memory(http) -> dict:
    r = http.get("/api/health/memory")
    assert r.status_code == 200, r.text
    return r.json()


def test_the_caches_stay_bounded_under_distinct_requests(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as http:
        for i in range(300):
            assert http.post("/api/fish", json={"tag": f"mem-{i}", "notes": NOTES}).status_code == 201
        size = len(http.get("/api/fish").content)
        assert MAX_BYTES / 30 < size <= MAX_ENTRY_BYTES  # ~700 kB: kept, and 30 of them are over the budget
        # answers of older data versions are dropped: rounds of distinct queries with a commit between
        for round_ in range(3):
            for q in range(8):
                assert http.get("/api/fish", params={"page": f"{round_}-{q}"}).status_code == 200
            http.post("/api/fish", json={"tag": f"commit-{round_}"})
        http.get("/api/fish", params={"page": "after"})
        cache = _memory(http)["response_cache"]
        assert 1 <= cache["entries"] <= 9, cache  # only answers made after the last commit (old: all 25)
        # within one version: at most the byte budget, however many distinct queries
        for q in range(30):
            assert http.get("/api/fish", params={"page": f"same-version-{q}"}).status_code == 200
        cache = _memory(http)["response_cache"]
        assert 0 < cache["bytes"] <= MAX_BYTES and cache["entries"] <= MAX_BYTES // size, cache
        # the cached answers are still the right ones
        assert len(http.get("/api/fish", params={"page": "same-version-29"}).json()) == 303
        # the results cache: at most MAX_RESULTS experiments' results
        for i in range(MAX_RESULTS + 8):
            e = http.post("/api/experiments", json={"name": f"mem-{i}", "control_mode": "fixed"})
            assert e.status_code == 201, e.text
            assert http.get(f"/api/experiments/{e.json()['id']}/results").status_code == 200
        results = _memory(http)["results_cache"]
        assert results["results"] == MAX_RESULTS, results
        assert _memory(http)["rss_mb"] > 0


def test_the_allocator_keeps_two_arenas_under_many_threads(tmp_path):
    """Tanks (each with its writer thread) and concurrent writes (the request thread pool): glibc would
    give threads up to 16 arenas on 2 cores (4 already at the start); the service keeps ARENAS."""
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path)) as srv, \
            httpx.Client(base_url=srv.url, timeout=60) as http:
        for i in range(6):
            r = http.post("/api/tanks", json={"name": f"arena-{i}", "kind": "sim"})
            assert r.status_code == 201, r.text

        def register(i: int) -> int:
            with httpx.Client(base_url=srv.url, timeout=60) as own:
                return own.post("/api/fish", json={"tag": f"arena-fish-{i}", "notes": NOTES}).status_code

        with ThreadPoolExecutor(12) as pool:
            assert set(pool.map(register, range(240))) == {201}
        memory = _memory(http)
        assert memory["threads"] >= 6 + 1 and memory["tanks"] == 7, memory  # the threads were there
        assert memory["malloc"]["arena_max"] == ARENAS, memory
        assert 1 <= memory["malloc"]["arenas"] <= ARENAS, memory
        time.sleep(TRIM_EVERY_S + 0.5)  # the next request after TRIM_EVERY_S gives freed pages back
        http.get("/api/fish", params={"page": "trim"})
        # (the trim runs after the answer is sent: waited for, not raced)
        wait_for(lambda: _memory(http)["malloc"]["trims"] >= 1, timeout_s=30, what="a malloc_trim after a request")
