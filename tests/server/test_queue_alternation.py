"""The modes of the trials that have not run follow the alternation after every removal and move, through
a real service; a trial taken off the queue is not listed among the finished trials of the results."""

from __future__ import annotations


from tests.support import http
from tests.support.server_process import unique
import pytest

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)


def call(server, method, path, body=None, expect=None):
    r = http.request(method, server.url + path, json=body, timeout=30)
    assert r.status_code == expect if expect else r.is_success, (r.status_code, r.text)
    return r.json() if r.content else None


def test_removing_or_moving_a_queued_trial_keeps_the_alternation(server):
    exp = call(server, "POST", "/api/experiments", {"name": unique("alt"), "control_mode": "fixed",
                                                    "first_mode": "fixed", "trial_duration_s": 20})
    fish = [call(server, "POST", "/api/fish", {"tag": unique("A"), "arrived_on": "2026-12-01"}) for _ in range(4)]
    trials = call(server, "POST", f"/api/experiments/{exp['id']}/trials/batch", {"fish_ids": [f["id"] for f in fish]})
    assert [t["mode"] for t in trials] == ["fixed", "competent", "fixed", "competent"]
    queue = lambda: [(t["id"], t["mode"]) for t in  # noqa: E731
                     call(server, "GET", f"/api/trials?status=queued&experiment_id={exp['id']}")]
    call(server, "POST", f"/api/trials/{trials[1]['id']}/abort")  # remove the second
    assert [m for _, m in queue()] == ["fixed", "competent", "fixed"], queue()
    assert call(server, "GET", f"/api/experiments/{exp['id']}")["next_mode"] == "competent"
    call(server, "POST", f"/api/trials/{trials[3]['id']}/move", {"position": 1})  # the last one runs next
    assert [i for i, _ in queue()] == [trials[3]["id"], trials[0]["id"], trials[2]["id"]]
    assert [m for _, m in queue()] == ["fixed", "competent", "fixed"], queue()
    # the removed trial is no finished trial: not among the left-out trials of the results
    res = call(server, "GET", f"/api/experiments/{exp['id']}/results")
    assert trials[1]["id"] not in {r["trial_id"] for r in res["left_out"]}
    # re-queued: its fish gets the next mode of the alternation
    again = call(server, "POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish[1]["id"]})
    assert again["mode"] == "competent"
    for i, _ in queue():
        call(server, "POST", f"/api/trials/{i}/abort")
