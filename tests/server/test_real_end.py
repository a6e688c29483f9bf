"""A trial's real end through a real service: SIGKILL the service mid-trial and start it again; the trial
is interrupted, and so say its summary's status, its stage events and its track file (the worker closed
the file with "ended (aborted)" when its service vanished)."""

from __future__ import annotations

import time

from controller.analysis.summary import summarise
from controller.config import load_config
from controller.tracks import read_track
from tests.support.server_process import ServerProcess, fast_config, wait_for
import pytest

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)


def test_a_trial_interrupted_by_a_crash_says_interrupted_everywhere(tmp_path):
    cfg_path = fast_config(tmp_path, trial_duration_s=600.0)
    srv = ServerProcess(tmp_path / "data", config=cfg_path, speed=100.0)
    srv.start()
    try:
        with srv.client() as c:
            f = c.register_fish("end-1", arrived_on="2026-12-01")
            e = c.create_experiment("end", "fixed", trial_duration_s=600)
            t = c.queue_trial(e["id"], fish_id=f["id"])
            c.start(t["id"])
            wait_for(lambda: ((c.live()["last"] or {}).get("trial_time_s") or 0) > 5, 60, "the trial stage")
            time.sleep(2.0)  # a flush of the track after that
        srv.kill()
        srv.start()
        with srv.client() as c:
            done = c.trial(t["id"])
        assert done["status"] == "interrupted"
        assert done["summary"]["status"] == "interrupted", done["summary"]["status"]
        ends = [x["text"] for x in done["events"] if x["type"] == "stage" and x["text"].startswith("ended (")]
        assert len(ends) == 1 and ends[0].startswith("ended (interrupted)"), ends
        track = read_track(next(srv.data_dir.rglob(f"trial-{t['id']:05d}-*.hdf5")))
        last = [ev.text for ev in track.events if ev.type == "stage" and ev.text.startswith("ended (")][-1]
        assert last.startswith("ended (interrupted)"), last
        assert summarise(track, load_config(cfg_path))["status"] == "interrupted"
    finally:
        srv.kill()
