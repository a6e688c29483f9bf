"""The audit log through a real service, second round (issue 22): one entry per change that happened
(of 20 simultaneous aborts one changes the trial; the others are answered 409 and logged nowhere), the
entry stored before the answer is sent (read right after the answer, without waiting), and a revoked
token refused on loopback too (401 naming whose token it was), where reads without a token stay open."""

from __future__ import annotations

import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("audit-races")
    # real time: the trial runs long enough for the aborts to meet it running
    with ServerProcess(tmp / "data", config=fast_config(tmp, trial_duration_s=60.0), speed=1.0) as s:
        yield s


def _audit(srv, **params) -> list[dict]:
    return http.get(srv.url + "/api/audit", params=params, timeout=10).json()


def test_twenty_simultaneous_aborts_are_one_change_and_one_entry(srv):
    with srv.client() as c:
        f = c.register_fish("race-abort", arrived_on="2026-11-01")
        e = c.create_experiment("race-abort", "fixed", trial_duration_s=60)
        t = c.queue_trial(e["id"], fish_id=f["id"])
        c.start(t["id"])
        wait_for(lambda: c.trial(t["id"])["status"] == "running", 30, "the trial to run")

        def abort(_):
            r = http.post(f"{srv.url}/api/trials/{t['id']}/abort", timeout=60)
            return r.status_code, r.json()

        with ThreadPoolExecutor(20) as pool:
            answers = list(pool.map(abort, range(20)))
        statuses = sorted(s for s, _ in answers)
        assert statuses == [200] + [409] * 19, statuses
        refused = [body["detail"] for s, body in answers if s == 409]
        # a loser that comes while the winner's abort is under way hears "being aborted already"; one that
        # comes after it is stored hears that the trial is aborted: either way, one change and one entry
        late = f"trial {t['id']} is aborted; "
        assert all("aborted already" in d or d.startswith(late) for d in refused), sorted(set(refused))
        assert c.trial(t["id"])["status"] == "aborted"
        rows = http.get(f"{srv.url}/api/trials/{t['id']}/audit", timeout=10).json()
        assert [r["action"] for r in rows] == ["queue", "start", "abort"]
        # and a queued trial: one abort takes it off the queue, the others find it aborted (409)
        q = c.queue_trial(e["id"], fish_id=f["id"])
        with ThreadPoolExecutor(20) as pool:
            codes = sorted(pool.map(lambda _: http.post(f"{srv.url}/api/trials/{q['id']}/abort",
                                                         timeout=60).status_code, range(20)))
        assert codes == [200] + [409] * 19, codes
        rows = http.get(f"{srv.url}/api/trials/{q['id']}/audit", timeout=10).json()
        assert [r["action"] for r in rows] == ["queue", "abort"]


def test_the_entry_is_stored_before_the_answer(srv):
    with httpx.Client(base_url=srv.url, timeout=10) as http:
        for i in range(30):
            made = http.post("/api/fish", json={"tag": f"before-answer-{i}", "arrived_on": "2026-11-01"})
            assert made.status_code == 201, made.text
            newest = http.get("/api/audit", params={"resource": "fish", "limit": 1}).json()  # no waiting
            assert (newest[0]["action"], newest[0]["resource_id"]) == ("register", made.json()["id"])
            edited = http.patch(f"/api/fish/{made.json()['id']}", json={"notes": "seen"})
            assert edited.status_code == 200, edited.text
            newest = http.get("/api/audit", params={"resource": "fish", "limit": 1}).json()
            assert (newest[0]["action"], newest[0]["resource_id"]) == ("edit", made.json()["id"])


def test_a_revoked_token_is_refused_on_loopback(tmp_path):
    def token(data, *args):
        return subprocess.run([sys.executable, "-m", "server.cli", "token", *args, "--data", str(data)],
                              capture_output=True, text=True, timeout=60)

    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path)) as s:
        made = token(s.data_dir, "create", "carol")
        assert made.returncode == 0, made.stderr
        carol = {"Authorization": f"Bearer {made.stdout.strip()}"}
        wait_for(lambda: http.post(s.url + "/api/fish", json={"tag": "anon"}).status_code == 401, 10,
                 "the token to count")
        assert http.get(s.url + "/api/fish", headers=carol).status_code == 200
        assert token(s.data_dir, "revoke", "carol").returncode == 0
        # no active token is left: changes are open again on loopback, but not with carol's old token
        wait_for(lambda: http.get(s.url + "/api/fish", headers=carol).status_code == 401, 10, "the revocation")
        for r in (http.get(s.url + "/api/fish", headers=carol),
                  http.post(s.url + "/api/fish", json={"tag": "by-carol"}, headers=carol)):
            assert r.status_code == 401 and "token of carol was revoked" in r.json()["detail"], r.text
            assert r.headers["www-authenticate"] == "Bearer"
        assert http.get(s.url + "/api/fish").status_code == 200  # reads without a token stay open
        assert http.post(s.url + "/api/fish", json={"tag": "anon-again"}).status_code == 201
        assert http.get(s.url + "/api/health", headers=carol).status_code == 200  # monitors keep working
        tags = {f["tag"] for f in http.get(s.url + "/api/fish").json()}
        assert "by-carol" not in tags and "anon-again" in tags
        assert not any(r["path"] == "/api/fish" and r["actor"] == "carol" for r in _audit(s))
