"""SIGTERM while a trial's end waits for a locked database (issue 22, 5), through a real service: another
program holds the SQLite file with BEGIN EXCLUSIVE (the default busy timeout of 10 s, as in production);
the trial completes, its end cannot be stored; SIGTERM (as `docker stop` sends) makes the service exit
within 10 s; started again once the lock is gone, the trial is recovered as completed from its track
file (the track is the record), with its summary."""

from __future__ import annotations

import sqlite3
import time

from controller.tracks import read_track
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for
import pytest

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)

EXIT_WITHIN_S = 10.0  # docker stop's grace period


def test_sigterm_while_the_end_waits_for_a_locked_database(tmp_path):
    cfg = fast_config(tmp_path, lid_prompt_after_s=3.0, box_prompt_after_s=3.0)
    srv = ServerProcess(tmp_path / "data", config=cfg, speed=25.0)
    srv.start()
    lock = None
    try:
        with srv.client() as c:
            f = c.register_fish(unique("term"))
            e = c.create_experiment(unique("term"), "fixed", trial_duration_s=20.0)
            t = c.queue_trial(e["id"], fish_id=f["id"])
            c.start(t["id"])
            lock = sqlite3.connect(srv.data_dir / "tankside.sqlite", isolation_level=None, timeout=10)
            lock.execute("BEGIN EXCLUSIVE")
            wait_for(lambda: c.live()["end_pending"], 60, "the trial's end waiting for the database")
        sent = time.monotonic()
        srv.proc.terminate()
        srv.proc.wait(EXIT_WITHIN_S + 5.0)
        took = time.monotonic() - sent
        print(f"SIGTERM with the database locked: exited in {took:.2f} s")
        assert took <= EXIT_WITHIN_S, f"exited after {took:.1f} s\n{srv.log_tail()}"
        lock.execute("ROLLBACK")
        lock.close()
        lock = None
        track = next((srv.data_dir / "tracks").glob(f"trial-{t['id']:05d}-*.hdf5"))
        assert read_track(track).summary is not None  # the worker closed its track: the trial completed
        srv.start()
        with srv.client() as c:
            got = c.trial(t["id"])
            assert got["status"] == "completed", got
            assert got["summary"] and got["summary"].get("status") == "completed"
            assert "track" in got["end_reason"], got["end_reason"]
    finally:
        if lock is not None:
            lock.execute("ROLLBACK")
            lock.close()
        srv.stop()
