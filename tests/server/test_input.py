"""Bad and racing input through a real service: strict bodies (no string for a number, no control or
bidirectional characters in a tag), ids beyond 2^63 and a NUL in a path are 4xx (not 500), the
connection survives an error, two requests for "the next fish due" both get one, and a read-only
data folder is one line."""

from __future__ import annotations

import concurrent.futures as cf
import subprocess
import sys
from collections import Counter

import httpx
import pytest

from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, unique

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    folder = tmp_path_factory.mktemp("input")
    with ServerProcess(folder / "data", config=fast_config(folder)) as s:
        yield s


@pytest.mark.parametrize("tag", ["a\x00b", "esc\x1b[31m", "rtl\u202eevil", "\u2066x", " lead"])
def test_tags_with_control_or_bidi_characters_are_refused(srv, tag):
    r = http.post(srv.url + "/api/fish", json={"tag": tag})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "tag", r.text


def test_numbers_must_be_numbers_and_in_range(srv):
    with srv.client() as c:
        f = c.register_fish(unique("strict"))
        e = c.create_experiment(unique("strict-exp"), "fixed")
    r = http.post(f"{srv.url}/api/fish/{f['id']}/body-sizes", json={"standard_length_mm": "20"})
    assert r.status_code == 422 and "number" in r.json()["detail"]
    assert http.post(f"{srv.url}/api/fish/{f['id']}/body-sizes", json={"standard_length_mm": 20}).status_code == 201
    r = http.post(f"{srv.url}/api/experiments/{e['id']}/trials/batch", json={"count": True})
    assert r.status_code == 422
    assert http.get(f"{srv.url}/api/experiments/{e['id']}/trials").json() == []  # nothing was queued
    for duration in (1e-300, 0.5, 0):
        r = http.post(srv.url + "/api/experiments", json={"name": unique("short"), "control_mode": "fixed",
                                                           "trial_duration_s": duration})
        assert r.status_code == 422 and "trial_duration_s" in r.text
    assert http.patch(f"{srv.url}/api/fish/{f['id']}", json={"tag": None}).status_code == 422
    assert http.post(f"{srv.url}/api/experiments/{e['id']}/trials/batch", json={}).status_code == 422


def test_huge_ids_and_nul_bytes_are_client_errors_and_keep_the_connection(srv):
    huge = 2**63
    with httpx.Client(base_url=srv.url) as http:  # one keep-alive connection for all of them
        for method, path in (("GET", f"/api/trials/{huge}"), ("POST", f"/api/trials/{huge}/start"),
                             ("POST", f"/api/trials/{huge * 4}/abort"), ("GET", f"/api/trials/{huge}/trace"),
                             ("GET", f"/api/fish/{huge}"), ("DELETE", f"/api/fish/{huge}"),
                             ("GET", f"/api/experiments/{huge}/results"),
                             ("GET", f"/api/trials?experiment_id={huge}")):
            r = http.request(method, path)
            assert 400 <= r.status_code < 500, (method, path, r.status_code, r.text)
            assert "detail" in r.json()
        r = http.get("/vendor/uplot/%00")
        assert r.status_code == 404
        r = http.post("/api/fish", json={"tag": unique("after-errors")})  # the same connection still works
        assert r.status_code == 201
        assert http.request("OPTIONS", "/api/fish").headers["allow"] == "GET, HEAD, POST"


def test_two_requests_for_the_next_fish_both_get_one(srv):
    with srv.client() as c:
        for _ in range(24):
            c.register_fish(unique("due"))
        e = c.create_experiment(unique("race"), "fixed")

    def queue(_):
        r = http.post(f"{srv.url}/api/experiments/{e['id']}/trials", json={}, timeout=60)
        return r.status_code, r.json()

    with cf.ThreadPoolExecutor(20) as pool:
        answers = list(pool.map(queue, range(20)))
    assert Counter(s for s, _ in answers) == {201: 20}, [a for s, a in answers if s != 201][:3]
    fish = [a["fish_id"] for _, a in answers]
    assert len(set(fish)) == 20  # different fish
    modes = Counter(t["mode"] for t in http.get(f"{srv.url}/api/experiments/{e['id']}/trials").json())
    assert modes == {"competent": 10, "fixed": 10}  # and the alternation holds


def test_a_read_only_data_folder_is_one_line(tmp_path):
    folder = tmp_path / "ro"
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1m", "tmpfs", str(folder)],
                             capture_output=True).returncode == 0
    if not mounted:  # not root: a folder without write permission does it
        folder.chmod(0o555)
    try:
        r = subprocess.run([sys.executable, "-m", "server.cli", "serve", "--data", str(folder), "--port", "0",
                            "--no-viewer"], capture_output=True, text=True, timeout=60)
    finally:
        if mounted:
            subprocess.run(["umount", "-l", str(folder)], capture_output=True)
        folder.chmod(0o755)
    if not mounted and r.returncode == 0:
        pytest.skip("this user can write into a read-only folder")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and str(folder) in lines[0] and "cannot be written" in lines[0] and "Traceback" not in r.stderr
