"""/api/trials against a real service running simulated trials at high speed: start, run, stop, abort,
conflicts (409), unknown ids (404), validation (422), alternation with finished and aborted trials,
acknowledgements on a tank that waits for them (sim-manual)."""

from __future__ import annotations

import time

import pytest

from controller.tracks import read_track
from server.client import ClientError
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, unique
from tests.support.server_process import wait_for as shared_wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

SUMMARY_KEYS = {"follow_count", "follow_total_s", "approach_count", "avoidance_mean", "carefulness_mean"}


def status_of(fn, *args, **kw) -> tuple[int, str]:
    with pytest.raises(ClientError) as e:
        fn(*args, **kw)
    return e.value.status, e.value.detail


def setup_trials(client, n: int, *, control: str = "fixed", duration_s: float = 20.0) -> tuple[dict, list[dict]]:
    fs = [client.register_fish(unique("fish"), arrived_on="2000-01-01") for _ in range(n)]
    e = client.create_experiment(unique("exp"), control, trial_duration_s=duration_s)
    return e, client.queue_batch(e["id"], fish_ids=[f["id"] for f in fs])



def wait_for(pred, timeout_s: float = 30.0, what: str = "condition"):
    return shared_wait_for(pred, timeout_s, what, poll_s=0.05)


def test_a_trial_runs_through_the_timeline_and_is_stored(client, tmp_path):
    _, (t,) = setup_trials(client, 1)
    started = client.start(t["id"])
    assert started["status"] == "running" and started["started_at"] and started["queue_position"] is None
    done = client.wait(t["id"], timeout_s=120)
    assert done["status"] == "completed" and done["ended_at"] and "duration" in done["end_reason"]
    assert SUMMARY_KEYS <= set(done["summary"]) and done["summary"]["duration_s"] == pytest.approx(20.0, abs=0.1)
    types = [e["type"] for e in done["events"]]
    assert {"prompt", "ack", "stage", "phase"} <= set(types)
    assert done["prompts"][0] == {"kind": "door_opened", "text": "Open the door of the start box",
                                  "due_at_s": 2.0, "acknowledged": True}
    assert done["track_available"]
    path = client.download_track(t["id"], tmp_path / "t.hdf5")
    track = read_track(path)
    assert track.n_steps > 20 * 25 and track.robot is not None and len(track.fish) == 1
    trace = client.trace(t["id"])
    assert not trace["running"]
    n = len(trace["t_s"])
    assert abs(n - track.n_steps / 5) <= 2  # 25 Hz recorded, 5 Hz trace (+ the last sample)
    assert all(len(trace[k]) == n for k in ("phase", "carefulness", "avoidance_score", "follow_score",
                                            "fish_xy", "robot_xy"))
    assert trace["phase"][0] == "milling" and trace["stage"][-1] == "ended"


def test_conflicts_and_unknown_ids(client, server):
    _, (long_trial, other) = setup_trials(client, 2, duration_s=600.0)
    a, b = long_trial["id"], other["id"]
    client.start(a)
    try:
        status, detail = status_of(client.start, b)
        assert status == 409 and f"trial {a} is running" in detail
        assert client.trial(b)["status"] == "queued"  # the refused start changed nothing
        assert status_of(client.start, a)[0] == 409
        assert status_of(client.stop, b)[0] == 409
        assert status_of(client.download_track, a, "unused.hdf5")[0] == 409
        status, detail = status_of(client.acknowledge, a, "door_opened")
        assert status == 409 and "sim-manual" in detail  # the simulated experimenter acknowledges here
        noted = client.note(a, "fish looks calm")
        note = [e for e in noted["events"] if e["type"] == "note"][-1]
        assert note["text"] == "fish looks calm" and note["t_s"] is not None
        live = client.trace(a)
        assert live["running"] and len(live["t_s"]) >= 1
    finally:
        aborted = client.abort(a)
    assert aborted["status"] == "aborted" and aborted["summary"] is None and aborted["track_available"]
    assert status_of(client.start, a)[0] == 409  # a finished trial never starts again
    assert status_of(client.abort, a)[0] == 409
    # the other one can run now; stopped early, its data are kept and analysed
    client.start(b)
    wait_for(lambda: client.trial(b)["events"], what="the first events")
    stopped = client.stop(b)
    assert stopped["status"] == "stopped" and stopped["summary"] is not None and stopped["track_available"]
    for path in ("start", "stop", "abort"):
        assert http.post(server.url + f"/api/trials/999999/{path}").status_code == 404
    for path in ("", "/track", "/trace"):
        assert http.get(server.url + f"/api/trials/999999{path}").status_code == 404
    assert http.post(server.url + "/api/trials/999999/events", json={"type": "note", "text": "x"}).status_code == 404


def test_alternation_counts_finished_but_not_aborted_trials(client):
    fs = [client.register_fish(unique("alt"), arrived_on="2000-01-01") for _ in range(4)]
    e = client.create_experiment(unique("alt"), "random", trial_duration_s=20.0)
    t1 = client.queue_trial(e["id"], fish_id=fs[0]["id"])
    assert t1["mode"] == "competent"
    client.start(t1["id"])
    assert client.wait(t1["id"], timeout_s=120)["status"] == "completed"
    t2 = client.queue_trial(e["id"], fish_id=fs[1]["id"])
    assert t2["mode"] == "random"
    client.start(t2["id"])
    assert client.abort(t2["id"])["status"] == "aborted"
    # aborted does not count: competent 1 (completed) vs random 0 -> random again
    t3 = client.queue_trial(e["id"], fish_id=fs[2]["id"])
    assert t3["mode"] == "random"
    # tie (1 : 1): the opposite of the most recent counted trial (t3, random) -> competent
    assert client.queue_trial(e["id"], fish_id=fs[3]["id"])["mode"] == "competent"
    # an aborted trial does not count, also one that had started: its fish can be queued again ...
    assert client.queue_trial(e["id"], fish_id=fs[1]["id"])["mode"] == "random"  # competent 2 : random 1
    # ... but a fish whose trial ran (or is queued) never is
    assert status_of(client.queue_trial, e["id"], fish_id=fs[0]["id"])[0] == 409
    assert status_of(client.queue_trial, e["id"], fish_id=fs[1]["id"])[0] == 409
    counts = client.experiment(e["id"])["counts"]
    assert counts == {"competent": {"completed": 1, "queued": 1}, "random": {"aborted": 1, "queued": 2}}


def test_list_in_queue_order_with_filters(client, server):
    e, ts = setup_trials(client, 3)
    listed = client.trials(experiment_id=e["id"])
    assert [t["id"] for t in listed] == [t["id"] for t in ts]
    queued = client.trials(status="queued")
    positions = [t["queue_position"] for t in queued]
    assert positions == list(range(1, len(queued) + 1))
    assert [t["id"] for t in client.trials(status="queued", experiment_id=e["id"])] == [t["id"] for t in ts]
    r = http.get(server.url + "/api/trials", params={"status": "finished"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "status"


def test_event_validation(client, server):
    _, (t,) = setup_trials(client, 1)
    url = server.url + f"/api/trials/{t['id']}/events"
    r = http.post(url, json={"type": "fish_jumped"})
    assert r.status_code == 422 and r.json()["errors"][0]["field"] == "type"
    r = http.post(url, json={"type": "note"})
    assert r.status_code == 422 and "note needs a text" in r.json()["detail"]
    assert client.trial(t["id"])["events"] == []
    status, detail = status_of(client.acknowledge, t["id"], "lid_removed")
    assert status == 409 and "not running" in detail
    assert client.note(t["id"], "before the trial")["events"][0]["t_s"] is None


def test_prompts_wait_for_the_api_on_a_manual_tank(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), tank="sim-manual") as srv, srv.client() as c:
        _, (t,) = setup_trials(c, 1)
        c.start(t["id"])
        live = wait_for(lambda: (lambda s: s if s["pending_prompts"] else None)(c.live()), what="the door prompt")
        assert live["pending_prompts"] == [{"kind": "door_opened", "text": "Open the door of the start box",
                                            "due_at_s": live["pending_prompts"][0]["due_at_s"]}]
        assert live["pending_prompts"][0]["due_at_s"] > 0
        assert live["stage"] == "acclimatisation" or live["stage"] is None
        # nothing happens without the acknowledgement: still pending a while later
        time.sleep(0.5)
        assert c.live()["pending_prompts"][0]["kind"] == "door_opened"
        status, detail = status_of(c.acknowledge, t["id"], "lid_removed")
        assert status == 409 and "door_opened" in detail
        c.acknowledge(t["id"], "door_opened")
        trial = wait_for(lambda: (lambda tr: tr if any(e["type"] == "ack" for e in tr["events"]) else None)(
            c.trial(t["id"])), what="the acknowledgement")
        assert trial["prompts"][0]["acknowledged"]
        assert [e["text"] for e in trial["events"] if e["type"] == "ack"] == ["door_opened"]
        assert c.stop(t["id"])["status"] == "stopped"


def _has_fork_server(srv: ServerProcess) -> bool:
    import psutil

    return any("forkserver" in " ".join(c.cmdline()) for c in psutil.Process(srv.proc.pid).children())


def test_the_fork_server_starts_when_a_trial_is_queued_or_waits_at_the_start(tmp_path):
    """A service that runs no trial does not import the controller a second time; a queued trial has the fork
    server ready (server/tank/trial_process.py), also when it was queued before the service started."""
    srv = ServerProcess(tmp_path / "data", config=fast_config(tmp_path))
    with srv, srv.client() as c:
        c.register_fish("fork-1", arrived_on="2000-01-01")
        e = c.create_experiment("fork-exp", "fixed", trial_duration_s=20.0)
        time.sleep(1.0)  # what the service would have started by now, it has
        assert not _has_fork_server(srv)
        (t,) = c.queue_batch(e["id"], count=1)
        wait_for(lambda: _has_fork_server(srv), 20.0, "the fork server after a trial was queued")
    with srv, srv.client() as c:  # the same data folder, the trial still queued
        wait_for(lambda: _has_fork_server(srv), 20.0, "the fork server at a start with a trial waiting")
        c.start(t["id"])
        assert c.wait(t["id"], timeout_s=120)["status"] == "completed"
