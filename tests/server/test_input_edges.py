"""Small input edges, each a clear 4xx through a real service (issue 22, 9): a float beyond 2^53 where a
whole number goes, a simulation speed that overflows, session field names with NUL or a path and values
with a TAB, bidirectional and zero-width characters in notes; and `--db` that is no URL is one line
with exit 2 (no traceback)."""

from __future__ import annotations

import subprocess
import sys

import httpx
import pytest

from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, unique

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("edges")
    with ServerProcess(tmp / "data", config=fast_config(tmp)) as s:
        yield s


def _queued(srv) -> dict:
    f = http.post(srv.url + "/api/fish", json={"tag": unique("edge")}).json()
    e = http.post(srv.url + "/api/experiments", json={"name": unique("edge"), "control_mode": "fixed",
                                                        "trial_duration_s": 20}).json()
    return http.post(srv.url + f"/api/experiments/{e['id']}/trials", json={"fish_id": f["id"]}).json()


def _refused(r: httpx.Response, *words: str) -> None:
    assert r.status_code == 422, (r.status_code, r.text)
    assert all(w in r.text for w in words), r.text


def test_a_float_beyond_2_53_is_refused_where_a_whole_number_goes(srv):
    t = _queued(srv)
    for position in (9007199254740992.0, 1e300, 2.0 ** 63):
        _refused(http.post(srv.url + f"/api/trials/{t['id']}/move", json={"position": position}), "range")
    _refused(http.post(srv.url + f"/api/trials/{t['id']}/move", json={"position": 9007199254740992}), "range")


def test_a_sim_speed_that_overflows_is_refused(srv):
    for speed in (5e-324, 1e-9, 0.0):
        _refused(http.post(srv.url + "/api/tanks", json={"name": unique("s"), "kind": "sim", "sim_speed": speed}),
                 "sim_speed")
    assert http.post(srv.url + "/api/tanks", json={"name": unique("s"), "kind": "sim", "sim_speed": 0.5}).status_code == 201


def test_session_names_and_values_are_plain_text(srv):
    t = _queued(srv)
    for session, word in (({"a\x00b": "x"}, "name"), ({"../../x": "x"}, "name"), ({"a/b": "x"}, "name"),
                          ({"experimenter": "Ann\tB"}, "one line"), ({"experimenter": "A\u200bnn"}, "one line")):
        _refused(http.patch(srv.url + f"/api/trials/{t['id']}", json={"session": session}), word)
    ok = http.patch(srv.url + f"/api/trials/{t['id']}", json={"session": {"water temperature (°C)": "25.5"}})
    assert ok.status_code == 200 and ok.json()["session"]["water temperature (°C)"] == "25.5", ok.text


@pytest.mark.parametrize("text", ["fish A\u202egnp.exe", "a\u200bb", "a\u200fb", "\ufeffnote", "a\u2066b"])
def test_notes_refuse_bidirectional_and_zero_width_characters(srv, text):
    t = _queued(srv)
    _refused(http.post(srv.url + f"/api/trials/{t['id']}/events", json={"type": "note", "text": text}),
             "control characters")


def test_a_database_url_that_is_none_is_one_line_and_exit_2(tmp_path):
    for cmd in (["serve"], ["db", "upgrade"]):
        r = subprocess.run([sys.executable, "-m", "server.cli", *cmd, "--db", "notaurl", "--data", str(tmp_path)],
                           capture_output=True, text=True, timeout=60)
        assert r.returncode == 2, (cmd, r.returncode, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and "not a database URL" in lines[0], (cmd, r.stderr)
