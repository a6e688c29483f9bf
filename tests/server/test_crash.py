"""SIGKILL the service during a trial, start it again: nothing stored is lost, the trial is interrupted
(not running), its track (flushed every second while it ran) is readable and `tankside analyze` works."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest

from controller.tracks import read_track
from tests.support.server_process import ServerProcess, fast_config
from tests.support.server_process import wait_for as shared_wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

SPEED = 100.0
FLUSH_INTERVAL_S = 1.0  # TrackWriter's default (wall clock)



def wait_for(pred, timeout_s: float = 60.0, what: str = "condition"):
    return shared_wait_for(pred, timeout_s, what, poll_s=0.05)


def test_a_killed_service_keeps_everything_and_marks_the_trial_interrupted(tmp_path):
    srv = ServerProcess(tmp_path / "data", config=fast_config(tmp_path), speed=SPEED)
    srv.start()
    try:
        with srv.client() as c:
            f1 = c.register_fish("crash-1", arrived_on="2026-12-01")
            c.register_fish("crash-2")  # a second fish, never in a trial
            c.add_body_size(f1["id"], 19.5)
            e = c.create_experiment("crash", "inverse", trial_duration_s=600)
            t1, t2 = c.queue_batch(e["id"], count=2)
            c.start(t1["id"])
            c.note(t1["id"], "before the crash")
            # let the trial run into its trial stage for a few seconds of trial time
            live = wait_for(lambda: (lambda s: s if (s["last"] or {}).get("trial_time_s") and
                                     s["last"]["trial_time_s"] > 5 else None)(c.live()), what="the trial stage")
            time.sleep(2 * FLUSH_INTERVAL_S)  # at least one flush after that
            last_step = c.live()["last"]["step"]
            before = {"fish": c.list_fish(), "experiments": c.experiments(), "t2": c.trial(t2["id"]),
                      "sizes": c.body_sizes(f1["id"]), "events": c.trial(t1["id"])["events"]}
        assert live["running"]
        srv.kill()  # SIGKILL: no shutdown code runs

        srv.start()
        with srv.client() as c:
            t = c.trial(t1["id"])
            assert t["status"] == "interrupted" and "interrupted" in t["end_reason"]
            assert t["ended_at"] and t["track_available"]
            assert t["summary"] is not None and t["summary"]["duration_s"] > 5  # analysed at start
            # nothing that was stored is lost
            assert [f["id"] for f in c.list_fish()] == [f["id"] for f in before["fish"]]
            assert c.body_sizes(f1["id"]) == before["sizes"]
            assert c.trial(t2["id"])["status"] == "queued"
            assert [x["id"] for x in c.experiments()] == [x["id"] for x in before["experiments"]]
            texts = [(e["type"], e["text"]) for e in t["events"]]
            for ev in before["events"]:
                assert (ev["type"], ev["text"]) in texts
            assert ("note", "before the crash") in texts
            assert any(k == "stage" and x.startswith("trial:") for k, x in texts)
            # the track holds everything up to the last flush before the kill
            path = c.download_track(t1["id"], tmp_path / "crashed.hdf5")
            track = read_track(path)
            assert track.n_steps >= last_step - 2 * FLUSH_INTERVAL_S * SPEED * 25
            assert track.tankside["trial_time_s"][track.n_steps - 1] > 5
            r = subprocess.run([sys.executable, "-m", "server.cli", "analyze", "--json", str(path)],
                               capture_output=True, text=True, timeout=120)
            assert r.returncode == 0, r.stderr
            assert json.loads(r.stdout)[0]["duration_s"] > 5
            # the tank is free again: the next trial runs
            assert c.health()["running_trial_id"] is None
            c.start(t2["id"])
            assert c.abort(t2["id"])["status"] == "aborted"
    finally:
        srv.stop()


def test_a_graceful_shutdown_stores_the_running_trial_as_interrupted(tmp_path):
    srv = ServerProcess(tmp_path / "data", config=fast_config(tmp_path), speed=SPEED)
    srv.start()
    try:
        with srv.client() as c:
            f = c.register_fish("graceful")
            e = c.create_experiment("graceful", "fixed", trial_duration_s=600)
            t = c.queue_trial(e["id"], fish_id=f["id"])
            c.start(t["id"])
            wait_for(lambda: c.trial(t["id"])["events"], what="the first events")
        # SIGTERM: uvicorn runs the lifespan's shutdown, then exits by the signal it caught (-15)
        assert srv.stop() in (0, -15)
        srv.start()
        with srv.client() as c:
            t = c.trial(t["id"])
            assert t["status"] == "interrupted" and "shut down" in t["end_reason"]
            assert t["summary"] is not None and t["track_available"]
    finally:
        srv.stop()
