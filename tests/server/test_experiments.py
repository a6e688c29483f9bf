"""/api/experiments against a real service: set-up, counts, queueing one or a batch, mode alternation,
a fish never queued twice, and failed requests that change nothing."""

from __future__ import annotations

import pytest

from server.client import ClientError
from tests.support import http
from tests.support.server_process import unique

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


def status_of(fn, *args, **kw) -> tuple[int, str]:
    with pytest.raises(ClientError) as e:
        fn(*args, **kw)
    return e.value.status, e.value.detail


def fish(client, n: int) -> list[dict]:
    return [client.register_fish(unique("fish"), arrived_on="2000-01-01") for _ in range(n)]


def test_create_and_read_back(client):
    name = unique("exp")
    e = client.create_experiment(name, "inverse", trial_duration_s=300)
    assert e["name"] == name and e["control_mode"] == "inverse" and e["trial_duration_s"] == 300
    assert e["first_mode"] == "competent" and e["modes"] == ["competent", "inverse"]
    assert e["next_mode"] == "competent" and e["counts"] == {"competent": {}, "inverse": {}}
    assert client.experiment(e["id"]) == e
    assert any(x["id"] == e["id"] for x in client.experiments())


def test_names_are_unique_and_bad_input_names_the_field(client, server):
    name = unique("exp")
    client.create_experiment(name, "fixed")
    n = len(client.experiments())
    assert status_of(client.create_experiment, name, "random")[0] == 409
    r = http.post(server.url + "/api/experiments", json={"name": unique("x"), "control_mode": "competent"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "control_mode"
    r = http.post(server.url + "/api/experiments",
                   json={"name": unique("x"), "control_mode": "fixed", "first_mode": "random"})
    assert r.status_code == 422 and "first_mode" in r.json()["detail"]
    r = http.post(server.url + "/api/experiments",
                   json={"name": unique("x"), "control_mode": "fixed", "trial_duration_s": 0})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "trial_duration_s"
    assert len(client.experiments()) == n
    assert status_of(client.experiment, 999999)[0] == 404
    assert status_of(client.queue_trial, 999999)[0] == 404


def test_alternation_from_first_mode_and_counts(client):
    # first_mode = the control mode: fixed, competent, fixed, competent ... ; counts per mode and status
    e = client.create_experiment(unique("alt"), "fixed", first_mode="fixed")
    fs = fish(client, 5)
    modes = [client.queue_trial(e["id"], fish_id=f["id"])["mode"] for f in fs]
    assert modes == ["fixed", "competent", "fixed", "competent", "fixed"]
    e = client.experiment(e["id"])
    assert e["counts"] == {"competent": {"queued": 2}, "fixed": {"queued": 3}}
    assert e["next_mode"] == "competent"


def test_queue_without_fish_takes_the_next_due(client):
    fish(client, 1)
    e = client.create_experiment(unique("next"), "random")
    due = client.list_fish(due=True)
    t = client.queue_trial(e["id"])
    assert t["fish_id"] == due[0]["id"] and t["status"] == "queued" and t["mode"] == "competent"
    assert t["queue_position"] >= 1 and t["prompts"] == [] and t["summary"] is None


def test_a_fish_is_never_queued_twice_in_any_experiment(client):
    f = fish(client, 1)[0]
    e1 = client.create_experiment(unique("once"), "fixed")
    e2 = client.create_experiment(unique("once"), "inverse")
    t = client.queue_trial(e1["id"], fish_id=f["id"])
    for e in (e1, e2):
        status, detail = status_of(client.queue_trial, e["id"], fish_id=f["id"])
        assert status == 409 and str(t["id"]) in detail
    assert client.experiment(e2["id"])["counts"] == {"competent": {}, "inverse": {}}


def test_batch_by_count_alternates_in_one_transaction(client):
    fish(client, 4)
    e = client.create_experiment(unique("batch"), "inverse")
    ts = client.queue_batch(e["id"], count=4)
    assert [t["mode"] for t in ts] == ["competent", "inverse", "competent", "inverse"]
    assert len({t["fish_id"] for t in ts}) == 4
    assert [t["queue_position"] for t in ts] == sorted(t["queue_position"] for t in ts)


def test_a_failed_batch_queues_nothing(client, server):
    fs = fish(client, 3)
    e = client.create_experiment(unique("fail"), "fixed")
    held = fs[2]
    client.queue_trial(e["id"], fish_id=held["id"])
    before = client.trials(experiment_id=e["id"])
    # one fish of the list is held: 409 and neither of the others is queued
    status, detail = status_of(client.queue_batch, e["id"], fish_ids=[fs[0]["id"], fs[1]["id"], held["id"]])
    assert status == 409 and held["tag"] in detail
    # unknown fish: 404
    assert status_of(client.queue_batch, e["id"], fish_ids=[fs[0]["id"], 999999])[0] == 404
    # more than are due: 409
    n_due = len(client.list_fish(due=True))
    status, detail = status_of(client.queue_batch, e["id"], count=n_due + 1)
    assert status == 409 and f"only {n_due}" in detail
    assert client.trials(experiment_id=e["id"]) == before
    assert {f["id"] for f in client.list_fish(due=True)} >= {fs[0]["id"], fs[1]["id"]}
    for body, field in (({"count": 2, "fish_ids": [1]}, "body"), ({}, "body"), ({"count": 0}, "count"),
                        ({"fish_ids": [fs[0]["id"], fs[0]["id"]]}, "body")):
        r = http.post(server.url + f"/api/experiments/{e['id']}/trials/batch", json=body)
        assert r.status_code == 422, body
        assert r.json()["errors"][0]["field"] == field
    assert client.trials(experiment_id=e["id"]) == before


def test_an_aborted_queued_trial_frees_its_fish_and_does_not_count(client):
    fs = fish(client, 2)
    e = client.create_experiment(unique("abort"), "random")
    t1 = client.queue_trial(e["id"], fish_id=fs[0]["id"])
    assert t1["mode"] == "competent"
    client.abort(t1["id"])
    assert client.trial(t1["id"])["status"] == "aborted"
    # the aborted trial does not count: the next is competent again (first_mode, as for the first)
    t2 = client.queue_trial(e["id"], fish_id=fs[1]["id"])
    assert t2["mode"] == "competent"
    # and the fish of the aborted (never started) trial can be queued again
    t3 = client.queue_trial(e["id"], fish_id=fs[0]["id"])
    assert t3["mode"] == "random"
    assert client.experiment(e["id"])["counts"]["competent"] == {"aborted": 1, "queued": 1}
