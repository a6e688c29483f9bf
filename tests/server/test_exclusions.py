"""What counts, through a real service (controller/analysis/counting.py): an emergency stop during the
acclimatisation ends the trial "stopped" but it is never analysed (its trial clock never started) and is
listed under left_out; an experimenter excludes a finished trial with a reason (PATCH /api/trials/{id}),
which leaves it out of the results, the CSV and the experiment's ``analysed`` counts, records who and
when in the audit log, and takes it in again; the experiment's ``analysed`` is the results' N."""

from __future__ import annotations

import csv
import io

import pytest

from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)

# 60 s of acclimatisation at 100x: 0.6 s of wall time to press the emergency stop in
PROTOCOL = {"acclimatisation_s": 60.0, "trial_duration_s": 20.0}


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exclusions")
    with ServerProcess(folder / "data", config=fast_config(folder, **PROTOCOL)) as s:
        yield s


def call(srv, method, path, body=None, expect=None):
    r = http.request(method, srv.url + path, json=body, timeout=60)
    if expect is not None:
        assert r.status_code == expect, (r.status_code, r.text)
    else:
        assert r.is_success, (r.status_code, r.text)
    return r.json() if r.headers.get("content-type", "").startswith("application/json") else r.text


def test_an_emergency_stop_before_the_fish_left_the_box_is_left_out_and_exclusions_count_everywhere(srv):
    with srv.client() as c:
        exp = c.create_experiment(unique("counts"), "fixed", trial_duration_s=20.0)
        fish = [c.register_fish(unique("X"), arrived_on="2000-01-01") for _ in range(3)]
        trials = c.queue_batch(exp["id"], fish_ids=[f["id"] for f in fish])
        assert [t["mode"] for t in trials] == ["competent", "fixed", "competent"]
        for t in trials[:2]:
            c.start(t["id"])
            assert c.wait(t["id"], timeout_s=120)["status"] == "completed"
        # the third: emergency stop while the robot mills in front of the closed box
        third = trials[2]["id"]
        c.start(third)
        wait_for(lambda: (c.get("/api/live").get("stage") or "").startswith("accl"), 20, "the acclimatisation")
        assert c.estop("default")["trial_id"] == third
        done = c.trial(third)
        assert done["status"] == "stopped" and done["summary"]["left_start_box_s"] is None

        res = call(srv, "GET", f"/api/experiments/{exp['id']}/results")
        assert res["N"] == {"competent": 1, "fixed": 1}, res["N"]
        why = {r["trial_id"]: r["reason"] for r in res["left_out"]}
        assert "never started" in why[third], why
        assert c.experiment(exp["id"])["analysed"] == res["N"]

        # excluding needs a reason; a queued trial cannot be excluded
        second = trials[1]["id"]
        bad = call(srv, "PATCH", f"/api/trials/{second}", {"excluded": True}, expect=422)
        assert "excluded_reason" in bad["detail"] and "why" in bad["detail"]
        t = call(srv, "PATCH", f"/api/trials/{second}", {"excluded": True, "excluded_reason": "the fish jumped"})
        assert t["excluded"] is True and t["excluded_reason"] == "the fish jumped"
        res = call(srv, "GET", f"/api/experiments/{exp['id']}/results")
        assert res["N"] == {"competent": 1, "fixed": 0}
        left = {r["trial_id"]: r for r in res["left_out"]}
        assert "the fish jumped" in left[second]["reason"] and left[second]["excluded"] is True
        assert second not in {r["trial_id"] for r in res["trials"]}
        assert c.experiment(exp["id"])["analysed"] == {"competent": 1, "fixed": 0}
        rows = list(csv.DictReader(io.StringIO(call(srv, "GET", f"/api/experiments/{exp['id']}/trials.csv"))))
        assert [int(r["trial_id [id]"]) for r in rows] == [trials[0]["id"]]
        audit = call(srv, "GET", f"/api/trials/{second}/audit")
        assert [a["action"] for a in audit][-1] == "exclude" and audit[-1]["at"]

        # in again
        t = call(srv, "PATCH", f"/api/trials/{second}", {"excluded": False})
        assert t["excluded"] is False and t["excluded_reason"] is None
        res = call(srv, "GET", f"/api/experiments/{exp['id']}/results")
        assert res["N"] == {"competent": 1, "fixed": 1}
        assert wait_for(lambda: [a["action"] for a in call(srv, "GET", f"/api/trials/{second}/audit")][-1] == "include",
                        10, "the audit entry of the inclusion")

        # a queued trial cannot be excluded
        queued = c.queue_trial(exp["id"], fish_id=c.register_fish(unique("X"), arrived_on="2000-01-01")["id"])
        r = call(srv, "PATCH", f"/api/trials/{queued['id']}", {"excluded": True, "excluded_reason": "x"}, expect=409)
        assert "once it has ended" in r["detail"]
        c.abort(queued["id"])


def test_typed_session_fields_and_notes_reach_the_csv_and_the_results(srv):
    with srv.client() as c:
        exp = c.create_experiment(unique("session"), "fixed", trial_duration_s=20.0)
        assert exp["session_field_types"] == [{"name": "experimenter", "kind": "text", "unit": None},
                                              {"name": "water temperature", "kind": "number", "unit": "°C"}]
        fish = c.register_fish(unique("S"), arrived_on="2000-01-01")
        t = c.queue_trial(exp["id"], fish_id=fish["id"])
        c.start(t["id"])
        assert c.wait(t["id"], timeout_s=120)["status"] == "completed"
        bad = call(srv, "PATCH", f"/api/trials/{t['id']}", {"session": {"water temperature": "warm"}}, expect=422)
        assert "water temperature" in bad["detail"] and "°C" in bad["detail"] and "26,5" in bad["detail"]
        done = call(srv, "PATCH", f"/api/trials/{t['id']}", {"session": {"water temperature": "26,5", "experimenter": "A. P."}})
        assert done["session"] == {"water temperature": 26.5, "experimenter": "A. P."}
        c.note(t["id"], "lid put back late")
        res = call(srv, "GET", f"/api/experiments/{exp['id']}/results")
        row = next(r for r in res["trials"] if r["trial_id"] == t["id"])
        assert row["session"]["water temperature"] == 26.5 and "lid put back late" in row["experimenter_notes"]
        rows = list(csv.DictReader(io.StringIO(call(srv, "GET", f"/api/experiments/{exp['id']}/trials.csv"))))
        assert rows[0]["water temperature [°C]"] == "26.5" and rows[0]["experimenter [text]"] == "A. P."
        assert "lid put back late" in rows[0]["experimenter_notes [text (JSON list)]"]
        # a field of the experimenter's own: name [unit] on the Experiments page is a number with its unit
        exp = call(srv, "PATCH", f"/api/experiments/{exp['id']}", {"session_fields": [
            "experimenter", {"name": "light", "kind": "number", "unit": "lx"}]})
        assert exp["session_fields"] == ["experimenter", "light"]
        bad = call(srv, "PATCH", f"/api/trials/{t['id']}", {"session": {"light": "bright"}}, expect=422)
        assert "lx" in bad["detail"]
