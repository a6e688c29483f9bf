"""The live state of several tanks against a real service: the live state, the tanks' overview and the
health messages say whether the running trial gives camera pictures (a simulated tank tracked from its
truth: no; one tracked through its rendered camera: yes), and the stream of every page, whatever tank it
follows, carries the prompts waiting on every tank (the hello's ``prompts``, then a ``prompts`` message at
each change: the prompt falling due on another tank, its acknowledgement, the trial's end) and every change
of a trial's record on any tank (``record`` messages: its end, a note, an exclusion)."""

from __future__ import annotations

import json
import time

import pytest
from websockets.sync.client import connect

from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    d = tmp_path_factory.mktemp("lab-live")
    cfg = fast_config(d, acclimatisation_s=4.0, trial_duration_s=600.0)  # the door prompt after 4 s
    with ServerProcess(d / "data", config=cfg, speed=4.0, tank="sim-manual") as s:
        yield s


@pytest.fixture(scope="module")
def c(srv):
    with srv.client() as client:
        client.create_tank("b", kind="sim-manual")
        yield client


def start_one(c, tank: str) -> dict:
    f = c.register_fish(unique("lab"), arrived_on="2000-01-01")
    e = c.create_experiment(unique("lab"), "fixed", trial_duration_s=600)
    t = c.queue_trial(e["id"], fish_id=f["id"], tank=tank)
    return c.start(t["id"], tank=tank)


def next_message(ws, pred, timeout_s: float = 20.0, what: str = "message") -> dict:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = json.loads(ws.recv(timeout=max(0.1, deadline - time.monotonic())))
        if pred(msg):
            return msg
    raise AssertionError(f"no {what} within {timeout_s} s")


def test_the_live_state_says_whether_the_running_trial_gives_camera_pictures(srv, c):
    assert c.get("/api/live", tank="b")["camera"] is False  # no trial running
    t = start_one(c, "b")  # tracked from the simulation's truth: no camera
    try:
        live = c.get("/api/live", tank="b")
        assert live["running"] and live["camera"] is False and live["camera_frame"] is None
        assert {x["name"]: x for x in c.tanks()}["b"]["live"]["camera"] is False
        with connect(srv.ws_url + "?tank=b") as ws:
            hello = json.loads(ws.recv(timeout=10))
            assert hello["type"] == "hello" and hello["live"]["camera"] is False
            health = next_message(ws, lambda m: m["type"] == "health", what="health message")
            assert health["tank"] == "b" and health["camera"] is False
    finally:
        c.abort(t["id"])
    c.post("/api/tanks", {"name": "cam", "kind": "sim-manual", "tracking": "camera",
                          "config": {"camera": {"resolution_px": 160}}})
    t = start_one(c, "cam")  # tracked through its rendered camera
    try:
        assert c.get("/api/live", tank="cam")["camera"] is True
        assert {x["name"]: x for x in c.tanks()}["cam"]["live"]["camera"] is True
        with connect(srv.ws_url + "?tank=cam") as ws:
            health = next_message(ws, lambda m: m["type"] == "health", what="health message")
            assert health["tank"] == "cam" and health["camera"] is True
        frame = wait_for(lambda: c.get("/api/live", tank="cam")["camera_frame"], 20, "the first camera picture")
        assert frame["width_px"] == 160 and frame["scale"] > 0
    finally:
        c.abort(t["id"])
    live = c.get("/api/live", tank="cam")
    assert live["camera"] is False and live["camera_frame"] is None  # the trial has ended


def test_every_page_gets_the_prompts_waiting_on_every_tank(srv, c):
    with connect(srv.ws_url) as ws:  # a page following the default tank
        hello = json.loads(ws.recv(timeout=10))
        tanks = {p["tank"]: p for p in hello["prompts"]}
        assert {"default", "b"} <= set(tanks) and tanks["b"]["prompts"] == [] and tanks["b"]["trial_id"] is None
        t = start_one(c, "b")
        try:
            raised = next_message(ws, lambda m: m["type"] == "prompts" and m["tank"] == "b" and m["prompts"],
                                  what="tank b's door prompt")
            assert raised["trial_id"] == t["id"] and raised["tank_kind"] == "sim-manual"
            assert [p["kind"] for p in raised["prompts"]] == ["door_opened"]
            assert set(raised["prompts"][0]) == {"kind", "text", "due_at_s"}
            # a page that connects now learns it from its hello
            with connect(srv.ws_url) as late:
                again = {p["tank"]: p for p in json.loads(late.recv(timeout=10))["prompts"]}
                assert [p["kind"] for p in again["b"]["prompts"]] == ["door_opened"]
            c.acknowledge(t["id"], "door_opened")
            cleared = next_message(ws, lambda m: m["type"] == "prompts" and m["tank"] == "b",
                                   what="tank b's prompts after the acknowledgement")
            assert cleared["prompts"] == [] and cleared["trial_id"] == t["id"]
        finally:
            c.abort(t["id"])
        ended = next_message(ws, lambda m: m["type"] == "prompts" and m["tank"] == "b",
                             what="tank b's prompts after its trial ended")
        assert ended == {"type": "prompts", "tank": "b", "tank_kind": "sim-manual", "trial_id": None, "prompts": []}


def test_a_record_change_on_one_tank_reaches_a_page_following_another(srv, c):
    """Notes, exclusions and a trial's end go to every page as ``record`` messages (docs/api.md), whatever
    tank it follows; the tank's own ``event`` and ``trial`` messages stay with that tank."""
    t = start_one(c, "b")
    with connect(srv.ws_url + "?tank=default") as ws:  # a page following the default tank
        assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        c.abort(t["id"])
        ended = next_message(ws, lambda m: m["type"] == "record" and m["trial_id"] == t["id"] and m["status"] == "aborted",
                             what="the record message of tank b's trial ending")
        assert ended["change"] == "trial" and ended["tank"] == "b" and ended["excluded"] is False
        assert ended["experiment_id"] == t["experiment_id"] and ended["fish_id"] == t["fish_id"]
        c.note(t["id"], "the water was cloudy")
        note = next_message(ws, lambda m: m["type"] == "record" and m["change"] == "note",
                            what="the record message of a note on tank b's trial")
        assert (note["trial_id"], note["tank"], note["text"]) == (t["id"], "b", "the water was cloudy")
        c.request("PATCH", f"/api/trials/{t['id']}", json={"excluded": True, "excluded_reason": "the fish jumped"})
        excluded = next_message(ws, lambda m: m["type"] == "record" and m["excluded"],
                                what="the record message of the exclusion")
        assert (excluded["change"], excluded["trial_id"], excluded["status"]) == ("trial", t["id"], "aborted")
    # the trial's own tank: its pages get the event and the trial message too, and the record message
    with connect(srv.ws_url + "?tank=b") as ws:
        assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        c.note(t["id"], "seen on b")
        kinds = set()
        while {"event", "record"} - kinds:
            m = next_message(ws, lambda m: m["type"] in ("event", "record"), what="the note's messages on tank b")
            if m["type"] == "event":
                assert m["trial_id"] == t["id"] and m["event"]["text"] == "seen on b"
            else:
                assert m["text"] == "seen on b"
            kinds.add(m["type"])


def queue_records(ws, what: str) -> dict:
    return next_message(ws, lambda m: m["type"] == "record" and m["change"] == "queue", what=what)


def test_every_queue_edit_reaches_every_page_as_a_queue_record(srv, c):
    """Queueing one trial or a batch, moving a trial, taking one off the queue and re-queueing its fish are
    each one ``record`` message with ``change`` ``queue`` to every page, whatever tank it follows: the trial
    the edit is about, every trial it touched (``trial_ids``: the batch, the trials whose mode the alternation
    changed) and the tank it is queued to. Session fields recorded are a ``session`` record."""
    fish = [c.register_fish(unique("q"), arrived_on="2000-01-01") for _ in range(4)]
    e = c.create_experiment(unique("queue"), "fixed", trial_duration_s=600)
    with connect(srv.ws_url + "?tank=default") as ws:  # a page following the default tank
        assert json.loads(ws.recv(timeout=10))["type"] == "hello"
        one = c.queue_trial(e["id"], fish_id=fish[0]["id"], tank="b")
        m = queue_records(ws, "the record of a trial queued to tank b")
        assert (m["trial_id"], m["trial_ids"], m["tank"], m["status"]) == (one["id"], [one["id"]], "b", "queued")
        assert (m["experiment_id"], m["fish_id"], m["fish_tag"]) == (e["id"], fish[0]["id"], fish[0]["tag"])

        batch = c.queue_batch(e["id"], fish_ids=[f["id"] for f in fish[1:]])
        m = queue_records(ws, "the record of a batch queued to any tank")
        assert m["trial_ids"] == [t["id"] for t in batch] and m["trial_id"] == batch[0]["id"] and m["tank"] is None

        before = {t["id"]: t["mode"] for t in c.get("/api/trials", experiment_id=e["id"])}
        c.post(f"/api/trials/{batch[-1]['id']}/move", {"position": 1})
        m = queue_records(ws, "the record of a move")
        after = {t["id"]: t["mode"] for t in c.get("/api/trials", experiment_id=e["id"])}
        changed = {i for i in after if after[i] != before[i]} - {batch[-1]["id"]}
        assert changed, (before, after)  # the move changed the alternation of others: they are named
        assert m["trial_id"] == batch[-1]["id"] and set(m["trial_ids"][1:]) == changed

        c.abort(batch[0]["id"])  # taken off the queue
        m = queue_records(ws, "the record of a trial taken off the queue")
        assert (m["trial_id"], m["status"], m["tank"]) == (batch[0]["id"], "aborted", None)
        requeued = c.queue_trial(e["id"], fish_id=batch[0]["fish_id"])  # its fish queued again
        m = queue_records(ws, "the record of the fish re-queued")
        assert m["trial_ids"] == [requeued["id"]] and m["fish_id"] == batch[0]["fish_id"]

        c.request("PATCH", f"/api/trials/{one['id']}", json={"session": {"experimenter": "Ada"}})
        m = next_message(ws, lambda m: m["type"] == "record" and m["change"] == "session", what="the session record")
        assert (m["trial_id"], m["tank"]) == (one["id"], "default")  # a queued trial's tank until it runs
    for t in c.get("/api/trials", experiment_id=e["id"], status="queued"):
        c.abort(t["id"])
