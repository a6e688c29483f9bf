"""The API behind the panel's day at the tank, against a real service (tests/server/conftest.py `server`): moving
queued trials, session fields, the parameters a trial ran with, archived and deleted experiments, tags
unique regardless of case, no arrival in the future, an aborted trial freeing its fish, "no fish is due"
in words, and notes sent to every live client."""

from __future__ import annotations

import json

import pytest
from websockets.sync.client import connect

from tests.support import http
from tests.support.server_process import unique, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


@pytest.fixture(scope="module")
def api(server):
    def call(method: str, path: str, body=None, expect: int | None = None):
        r = http.request(method, server.url + path, json=body, timeout=30)
        if expect is not None:
            assert r.status_code == expect, (r.status_code, r.text)
        else:
            assert r.is_success, (r.status_code, r.text)
        return r.json() if r.content else None
    return call


def new_experiment(api, **kw) -> dict:
    return api("POST", "/api/experiments", {"name": unique("day"), "control_mode": "fixed", "trial_duration_s": 20, **kw})


def new_fish(api, n: int) -> list[dict]:
    return [api("POST", "/api/fish", {"tag": unique("D"), "arrived_on": "2026-12-01"}) for _ in range(n)]


def test_moving_queued_trials(api):
    exp = new_experiment(api)
    fish = new_fish(api, 3)
    trials = api("POST", f"/api/experiments/{exp['id']}/trials/batch", {"fish_ids": [f["id"] for f in fish]})
    ids = [t["id"] for t in trials]
    queued = lambda: [t["id"] for t in api("GET", f"/api/trials?status=queued&experiment_id={exp['id']}")]
    assert queued() == ids
    order = api("POST", f"/api/trials/{ids[2]}/move", {"position": 1})
    assert [t["id"] for t in order if t["experiment_id"] == exp["id"]] == [ids[2], ids[0], ids[1]]
    assert queued() == [ids[2], ids[0], ids[1]]
    assert api("GET", f"/api/trials/{ids[2]}")["queue_position"] < api("GET", f"/api/trials/{ids[0]}")["queue_position"]
    api("POST", f"/api/trials/{ids[2]}/move", {"position": 99})  # past the end: last
    assert queued()[-1] == ids[2]
    # a trial queued later still comes last
    later = api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": new_fish(api, 1)[0]["id"]})
    assert queued()[-1] == later["id"]
    api("POST", f"/api/trials/{ids[0]}/abort")
    r = api("POST", f"/api/trials/{ids[0]}/move", {"position": 1}, expect=409)
    assert "only a queued trial" in r["detail"]
    api("POST", f"/api/trials/{ids[1]}/move", {"position": 0}, expect=422)
    for t in api("GET", f"/api/trials?status=queued&experiment_id={exp['id']}"):
        api("POST", f"/api/trials/{t['id']}/abort")


def test_session_fields_run_parameters_and_an_aborted_trial_freeing_its_fish(api):
    exp = new_experiment(api)
    assert exp["session_fields"] == ["experimenter", "water temperature"]
    assert exp["session_field_types"][1] == {"name": "water temperature", "kind": "number", "unit": "°C"}
    exp = api("PATCH", f"/api/experiments/{exp['id']}", {"session_fields": ["experimenter", "light (lx)"]})
    assert exp["session_fields"] == ["experimenter", "light (lx)"]
    (fish,) = new_fish(api, 1)
    t = api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
    assert t["experiment_name"] == exp["name"] and t["session"] == {} and t["run_parameters"] is None
    t = api("PATCH", f"/api/trials/{t['id']}", {"session": {"experimenter": " A. Person ", "light (lx)": "300"}})
    assert t["session"] == {"experimenter": "A. Person", "light (lx)": "300"}
    t = api("PATCH", f"/api/trials/{t['id']}", {"session": {"light (lx)": None}})
    assert t["session"] == {"experimenter": "A. Person"}
    api("PATCH", f"/api/trials/{t['id']}", {"notes": "x"}, expect=422)
    started = api("POST", f"/api/trials/{t['id']}/start")
    p = started["run_parameters"]
    assert p["software_version"] and p["tank_kind"] == "sim" and p["sim_speed"] > 1
    assert p["config"]["protocol"]["trial_duration_s"] == 20.0
    api("POST", f"/api/trials/{t['id']}/abort")
    # the aborted trial had started; it does not count, so its fish is due and can be queued again
    assert fish["id"] in [f["id"] for f in api("GET", "/api/fish?due=true")]
    again = api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]}, expect=201)
    api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]}, expect=409)
    api("POST", f"/api/trials/{again['id']}/abort")


def test_experiments_archived_and_deleted(api):
    exp = new_experiment(api)
    api("DELETE", f"/api/experiments/{exp['id']}", expect=204)
    api("GET", f"/api/experiments/{exp['id']}", expect=404)
    exp = new_experiment(api)
    (fish,) = new_fish(api, 1)
    t = api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
    r = api("DELETE", f"/api/experiments/{exp['id']}", expect=409)
    assert "has 1 trial" in r["detail"]
    api("POST", f"/api/trials/{t['id']}/abort")
    assert api("PATCH", f"/api/experiments/{exp['id']}", {"archived": True})["archived"] is True
    r = api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]}, expect=409)
    assert "archived" in r["detail"]
    assert api("PATCH", f"/api/experiments/{exp['id']}", {"archived": False})["archived"] is False


def test_fish_tags_regardless_of_case_and_no_arrival_in_the_future(api):
    tag = unique("Case")
    f = api("POST", "/api/fish", {"tag": tag.upper()})
    r = api("POST", "/api/fish", {"tag": tag.lower()}, expect=409)
    assert "regardless of case" in r["detail"]
    other = api("POST", "/api/fish", {"tag": unique("Other")})
    api("PATCH", f"/api/fish/{other['id']}", {"tag": tag.lower()}, expect=409)
    api("PATCH", f"/api/fish/{f['id']}", {"tag": tag.lower()}, expect=200)  # its own tag in other letters
    r = api("POST", "/api/fish", {"tag": unique("Future"), "arrived_on": "2099-01-01"}, expect=422)
    assert "in the future" in r["detail"]
    api("PATCH", f"/api/fish/{f['id']}", {"arrived_on": "2099-01-01"}, expect=422)
    api("POST", f"/api/fish/{f['id']}/body-sizes", {"standard_length_mm": 20.5})
    got = api("GET", f"/api/fish/{f['id']}")
    assert got["standard_length_mm"] == 20.5 and got["standard_length_measured_at"].endswith("Z")


def test_no_fish_due_says_why(api):
    exp = new_experiment(api)
    for f in api("GET", "/api/fish?due=true"):
        api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": f["id"]})
    r = api("POST", f"/api/experiments/{exp['id']}/trials", {}, expect=409)
    assert "has a trial already" in r["detail"] and "/api" not in r["detail"]
    for t in api("GET", f"/api/trials?status=queued&experiment_id={exp['id']}"):
        api("POST", f"/api/trials/{t['id']}/abort")


def test_a_note_is_sent_to_every_live_client(server, api):
    exp = new_experiment(api)
    (fish,) = new_fish(api, 1)
    t = api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
    with connect(server.ws_url, open_timeout=10) as a, connect(server.ws_url, open_timeout=10) as b:
        for ws in (a, b):
            assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        api("POST", f"/api/trials/{t['id']}/events", {"type": "note", "text": "fish looks calm"})
        # typed events (docs/api.md, EventMessage): an event carries stage, end_reason and prompt_kind
        # (null where they do not apply); the old "prompt" key is prompt_kind now
        note_event = {"t_s": None, "type": "note", "text": "fish looks calm", "stage": None, "end_reason": None,
                      "prompt_kind": None}
        for ws in (a, b):
            def note():
                msg = json.loads(ws.recv(timeout=10))
                return msg["type"] == "event" and msg["event"] == note_event and msg
            assert wait_for(note, 10, "the note as an event message")["trial_id"] == t["id"]
    api("POST", f"/api/trials/{t['id']}/abort")
