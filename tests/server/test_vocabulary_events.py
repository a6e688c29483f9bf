"""One vocabulary, no state parsed out of text: events carry typed fields (stage, end_reason, prompt_kind)
from the control loop through the track file, the worker's messages and the database (migration 0008
fills them for stored events); the worker says which timed prompt comes next; GET /api/meta serves the
statuses, labels and units the panel shows."""

from __future__ import annotations

import json
import sqlite3

import h5py
import numpy as np
import pytest
from websockets.sync.client import connect

from controller.analysis.measures import MEASURES
from controller.analysis.summary import summarise
from controller.config import load_config
from controller.experimenter import SimulatedExperimenter
from controller.loop import TrialPlan, TrialRun, run_unpaced
from controller.trial_log import Event
from controller.statuses import FINISHED_STATUSES, INCLUDABLE_STATUSES
from controller.tracks import read_track
from server import db
from tests.support.scripted_world import ScriptedWorld
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # one test starts a real `tankside serve` process

SHORT = {"protocol": {"acclimatisation_s": 4.0, "trial_duration_s": 20.0, "lid_prompt_after_s": 6.0,
                      "box_prompt_after_s": 6.0, "max_emergence_s": 30.0, "experimenter_reaction_s": 1.0}}


def _leaves_at(t_leave: float):
    def path(t, world):
        if t < t_leave:
            return (-45.0, -45.0)
        s = min(1.0, (t - t_leave) / 2.0)
        return (-45.0 + 45.0 * s, -45.0 + 45.0 * s)
    return path


def _run(tmp_path, t_leave: float = 1e9):
    cfg = load_config(overrides=SHORT)
    run = TrialRun(cfg, plan=TrialPlan("fixed", 2), world=ScriptedWorld(_leaves_at(t_leave)),
                   track_path=tmp_path / "t.hdf5", experimenter=SimulatedExperimenter(1.0))
    return cfg, run


# -- the control loop and the track file ------------------------------------------------------------------
def test_the_loops_events_carry_stage_end_reason_and_prompt_kind(tmp_path):
    cfg, run = _run(tmp_path, t_leave=8.0)
    summary = run_unpaced(run)
    stages = [(e.stage, e.end_reason) for e in run.events if e.type == "stage"]
    assert stages == [("emergence", None), ("trial", None), ("ended", "completed")]
    assert [e.prompt_kind for e in run.events if e.type in ("prompt", "ack")][:2] == ["door_opened", "door_opened"]
    assert all(e.stage is None and e.end_reason is None for e in run.events if e.type != "stage")
    # the file keeps them, and the summary's status is the field's
    track = read_track(tmp_path / "t.hdf5")
    assert [(e.type, e.stage, e.end_reason, e.prompt_kind) for e in track.events] == \
        [(e.type, e.stage, e.end_reason, e.prompt_kind) for e in run.events]
    assert summary["status"] == "completed" and summarise(track, cfg)["status"] == "completed"


def test_the_summary_reads_the_end_reason_not_the_text(tmp_path):
    cfg, run = _run(tmp_path, t_leave=8.0)
    run_unpaced(run)
    path = tmp_path / "t.hdf5"
    with h5py.File(path, "r+") as f:  # the text says completed, the field says stopped: the field wins
        ev = f["tankside/events"][()]
        end = [i for i, r in enumerate(ev) if r["end_reason"] == b"completed"]
        assert len(end) == 1
        row = ev[end[0]]
        row["end_reason"] = "stopped"
        f["tankside/events"][end[0]] = row
    track = read_track(path)
    assert track.events[end[0]].text.startswith("ended (completed)")
    assert summarise(track, cfg)["status"] == "stopped"


def test_a_track_file_from_before_the_typed_fields_is_read_with_them(tmp_path):
    cfg, run = _run(tmp_path, t_leave=8.0)
    run_unpaced(run)
    path = tmp_path / "t.hdf5"
    old = np.dtype([("t_s", "<f8"), ("type", h5py.string_dtype("utf-8")), ("text", h5py.string_dtype("utf-8"))])
    with h5py.File(path, "r+") as f:  # the events as older Tankside wrote them: (t_s, type, text)
        rows = [(r["t_s"], r["type"], r["text"]) for r in f["tankside/events"][()]]
        del f["tankside/events"]
        f["tankside"].create_dataset("events", data=np.array(rows, dtype=old))
    track = read_track(path)
    assert [(e.stage, e.end_reason) for e in track.events if e.type == "stage"] == \
        [("emergence", None), ("trial", None), ("ended", "completed")]
    assert {e.prompt_kind for e in track.events if e.type in ("prompt", "ack")} == {"door_opened"}
    assert all(e.prompt_kind is None for e in track.events if e.type == "phase")
    assert summarise(track, cfg)["status"] == "completed"


def test_next_prompt_follows_the_timeline(tmp_path):
    _, run = _run(tmp_path)  # the fish never leaves: door, lid and box are all prompted
    seen = []
    while not run.done:
        nxt = run.next_prompt()
        if not seen or seen[-1] != nxt:
            seen.append(nxt)
        run.step()
    prompts = {e.prompt_kind: e.t_s for e in run.events if e.type == "prompt"}
    door_ack = next(e.t_s for e in run.events if e.type == "ack" and e.prompt_kind == "door_opened")
    assert seen[0] == ("door_opened", 4.0)
    kinds = [s[0] if s else None for s in seen]
    assert kinds == ["door_opened", None, "lid_removed", "box_removed", None]
    assert seen[2][1] == pytest.approx(door_ack + 6.0) and seen[3][1] == pytest.approx(prompts["lid_removed"] + 6.0)
    # each prompt fell due when next_prompt said it would (to a step)
    assert prompts["lid_removed"] == pytest.approx(seen[2][1], abs=0.05)
    assert prompts["box_removed"] == pytest.approx(seen[3][1], abs=0.05)


def test_event_as_dict_names_the_typed_fields():
    ev = Event(1.23456, "stage", "ended (stopped): by hand", stage="ended", end_reason="stopped")
    assert ev.as_dict() == {"t_s": 1.2346, "type": "stage", "text": "ended (stopped): by hand", "stage": "ended",
                            "end_reason": "stopped", "prompt_kind": None}


# -- the migration ----------------------------------------------------------------------------------------
OLD_EVENTS = [
    ("prompt", "door_opened"), ("ack", "door_opened"),
    ("stage", "emergence: door open, milling until the fish has left the box"),
    ("stage", "trial: the fish left the start box 3.20 s after the door opened"),
    ("note", "ended (stopped): only a note"), ("ack", "lid_removed"),
    ("stage", "ended (stopped): stopped by the experimenter"), ("phase", "milling -> approach: x"),
]
TYPED = [(None, None, "door_opened"), (None, None, "door_opened"), ("emergence", None, None),
         ("trial", None, None), (None, None, None), (None, None, "lid_removed"), ("ended", "stopped", None),
         (None, None, None)]


def _insert_old_events(execute) -> None:
    execute("INSERT INTO fish (id, tag, created_at) VALUES (1, 'f', '2026-01-01')")
    execute("INSERT INTO experiment (id, name, kind, control_mode, trial_duration_s, first_mode, created_at) "
            "VALUES (1, 'e', 'experiment', 'fixed', 600, 'competent', '2026-01-01')")
    execute("INSERT INTO trial (id, experiment_id, fish_id, mode, status, seed, created_at) "
            "VALUES (1, 1, 1, 'fixed', 'stopped', 7, '2026-01-01')")
    for i, (type_, text) in enumerate(OLD_EVENTS, start=1):
        execute("INSERT INTO trial_event (id, trial_id, t_s, type, text, source, created_at) "
                f"VALUES ({i}, 1, {float(i)}, '{type_}', '{text}', 'controller', '2026-01-01')")


def test_0008_gives_the_stored_events_their_typed_fields(tmp_path):
    path = tmp_path / "old.sqlite"
    url = f"sqlite:///{path}"
    db.upgrade(url, "0007")
    con = sqlite3.connect(path)
    _insert_old_events(con.execute)
    con.commit()
    con.close()
    db.upgrade(url)
    con = sqlite3.connect(path)
    assert con.execute("SELECT stage, end_reason, prompt_kind FROM trial_event ORDER BY id").fetchall() == TYPED
    assert [r[0] for r in con.execute("SELECT text FROM trial_event ORDER BY id")] == [t for _, t in OLD_EVENTS]
    con.close()
    db.downgrade(url, "0007")
    con = sqlite3.connect(path)
    assert {r[1] for r in con.execute("PRAGMA table_info(trial_event)")}.isdisjoint({"stage", "end_reason", "prompt_kind"})
    assert [r[0] for r in con.execute("SELECT text FROM trial_event ORDER BY id")] == [t for _, t in OLD_EVENTS]
    con.close()


def test_0008_on_postgresql(postgres):
    from sqlalchemy import create_engine, text

    url = postgres.new_database()
    db.upgrade(url, "0007")
    engine = create_engine(url)
    try:
        with engine.begin() as conn:
            _insert_old_events(lambda sql: conn.execute(text(sql)))
        db.upgrade(url)
        with engine.connect() as conn:
            rows = conn.execute(text("SELECT stage, end_reason, prompt_kind FROM trial_event ORDER BY id")).all()
        assert [tuple(r) for r in rows] == TYPED
        db.downgrade(url, "0007")
    finally:
        engine.dispose()


# -- the service ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def manual(tmp_path_factory):
    """A simulated tank whose prompts wait for the API; the door after 40 s of track time (speed 20: 2 s)."""
    d = tmp_path_factory.mktemp("vocab")
    cfg = fast_config(d, acclimatisation_s=40.0, lid_prompt_after_s=20.0, box_prompt_after_s=20.0)
    with ServerProcess(d / "data", config=cfg, speed=20.0, tank="sim-manual") as srv, srv.client() as c:
        yield srv, c


def _until(ws, pred, timeout_s: float = 60.0) -> dict:
    while True:
        msg = json.loads(ws.recv(timeout=timeout_s))
        if pred(msg):
            return msg


def test_the_worker_sends_the_next_prompt_and_stored_events_have_typed_fields(manual):
    srv, c = manual
    f = c.register_fish(unique("vocab"))
    e = c.create_experiment(unique("vocab"), "fixed", trial_duration_s=600)
    t = c.queue_trial(e["id"], fish_id=f["id"])
    with connect(srv.ws_url) as ws:
        c.start(t["id"])
        first = _until(ws, lambda m: m["type"] == "next_prompt")
        assert first == {"type": "next_prompt", "trial_id": t["id"], "kind": "door_opened",
                         "text": "Open the door of the start box", "due_at_s": 40.0}
        assert c.live()["next_prompt"] == {"kind": "door_opened", "text": "Open the door of the start box",
                                           "due_at_s": 40.0}
        none_timed = _until(ws, lambda m: m["type"] == "next_prompt")  # the door is due: nothing timed
        assert none_timed["kind"] is None and none_timed["due_at_s"] is None
        wait_for(lambda: [p["kind"] for p in c.live()["pending_prompts"]] == ["door_opened"], 30, "the door prompt")
        c.post(f"/api/trials/{t['id']}/events", {"type": "door_opened"})
        ack = _until(ws, lambda m: m["type"] == "event" and m["event"]["type"] == "ack")["event"]
        lid = _until(ws, lambda m: m["type"] == "next_prompt")
        assert ack["prompt_kind"] == "door_opened"
        assert lid["kind"] == "lid_removed" and lid["due_at_s"] == pytest.approx(ack["t_s"] + 20.0)
    c.post(f"/api/trials/{t['id']}/abort")
    trial = c.get(f"/api/trials/{t['id']}")
    evs = trial["events"]
    assert all({"stage", "end_reason", "prompt_kind"} <= set(ev) for ev in evs)
    stages = [(ev["stage"], ev["end_reason"]) for ev in evs if ev["type"] == "stage"]
    assert stages[0] == ("emergence", None) and stages[-1] == ("ended", "aborted")
    assert [ev["prompt_kind"] for ev in evs if ev["type"] in ("prompt", "ack")][:2] == ["door_opened", "door_opened"]
    assert [p["kind"] for p in trial["prompts"]][:1] == ["door_opened"] and trial["prompts"][0]["acknowledged"]
    assert c.live()["next_prompt"] is None  # no trial runs


def test_meta_serves_statuses_labels_and_units(manual):
    _, c = manual
    meta = c.get("/api/meta")
    assert meta["finished_statuses"] == [s.value for s in FINISHED_STATUSES]
    assert meta["includable_statuses"] == [s.value for s in INCLUDABLE_STATUSES] == ["completed", "stopped", "interrupted"]
    assert meta["default_included_statuses"] == ["completed", "stopped"]
    assert "aborted" in meta["finished_statuses"] and "aborted" not in meta["includable_statuses"]
    measures = {m["key"]: m for m in meta["measures"]}
    assert measures["follow_mean_s"] == {"key": "follow_mean_s", "label": "Mean follow episode", "unit": "s"}
    assert measures["fish_speed_mean"]["unit"] == "cm/s" and measures["approach_count"]["unit"] is None
    assert [m["key"] for m in meta["measures"]] == [m.key for m in MEASURES]
    assert "timeline" not in meta  # the worker says when the next prompt falls due (next_prompt)
