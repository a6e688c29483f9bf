"""PostgreSQL lost while a trial runs (the real server of tests/server/conftest.py's ``postgres``, stopped with
``pg_ctl stop`` mid-trial and started again): the trial goes on (telemetry, track file), its end waits
for the database, and once the database is back its end, summary and events are stored and the service
goes on serving (the next trial runs)."""

from __future__ import annotations

import json
import time

from websockets.sync.client import connect

import pytest

from controller.tracks import read_track
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # a real service on a throw-away PostgreSQL

SPEED = 4.0
TRIAL_S = 16.0  # simulated seconds: ~4 s of wall time at SPEED


def test_a_trial_outlives_a_postgresql_outage_and_its_end_is_stored_when_it_is_back(tmp_path, postgres):
    url = postgres.new_database()
    # the prompts come early, so that a shy fish leaves the start box within seconds (without them one that
    # waits for the box to be lifted at 6 min takes 90 s of wall time at SPEED)
    cfg = fast_config(tmp_path, acclimatisation_s=1.0, trial_duration_s=TRIAL_S, lid_prompt_after_s=3.0,
                      box_prompt_after_s=3.0)
    srv = ServerProcess(tmp_path / "data", config=cfg, speed=SPEED, tank="sim", extra_args=("--db", url))
    srv.start()
    paused = False
    try:
        with srv.client() as c:
            fs = [c.register_fish(unique("outage")) for _ in range(2)]
            e = c.create_experiment(unique("outage"), "fixed", trial_duration_s=TRIAL_S)
            t1, t2 = c.queue_batch(e["id"], fish_ids=[f["id"] for f in fs])
            with connect(srv.ws_url, open_timeout=10) as ws:
                c.start(t1["id"])
                c.note(t1["id"], "before the outage")
                wait_for(lambda: ((c.live()["last"] or {}).get("trial_time_s") or 0) > 2, 60, "the trial running")
                postgres.pause()
                paused = True
                lost_at = time.monotonic()
                # the trial goes on without the database: telemetry keeps coming, to its end
                seen: list[float] = []
                while time.monotonic() - lost_at < 15 and (not seen or seen[-1] < TRIAL_S - 1):
                    msg = json.loads(ws.recv(timeout=5))
                    if msg.get("type") == "telemetry" and msg.get("trial_id") == t1["id"] and msg.get("trial_time_s"):
                        seen.append(msg["trial_time_s"])
                assert seen and seen[-1] >= TRIAL_S - 1, seen[-5:]
                # its end waits for the database; the service answers meanwhile (503 naming the database)
                r = wait_for(lambda: (r := http.get(srv.url + "/api/trials/%d" % t1["id"], timeout=10))
                             .status_code == 503 and r, 10, "a 503 while the database is away")
                assert "database" in r.json()["detail"].lower(), r.text
                time.sleep(1.0)
                assert srv.proc.poll() is None, srv.log_tail()
                postgres.resume()
                paused = False
            # once the database is back the end is stored, with the summary and every event of the track
            done = c.wait(t1["id"], timeout_s=60)
            assert done["status"] == "completed", done
            assert abs(done["summary"]["duration_s"] - TRIAL_S) < 1.0, done["summary"]
            stored = {(ev["type"], ev["text"]) for ev in done["events"]}
            assert ("note", "before the outage") in stored
            track = read_track(tmp_path / "data" / done_track(c, t1["id"]))
            assert {(ev.type, ev.text) for ev in track.events} <= stored
            # and the service goes on: the next trial runs and is stored
            c.start(t2["id"])
            assert c.wait(t2["id"], timeout_s=60)["status"] == "completed"
    finally:
        if paused:
            postgres.resume()
        srv.stop()


def done_track(c, trial_id: int) -> str:
    """The track's path in the data folder (the trial's run parameters do not say it; the file name does)."""
    t = c.trial(trial_id)
    assert t["track_available"], t
    return f"tracks/trial-{trial_id:05d}-{t['mode']}.hdf5"
