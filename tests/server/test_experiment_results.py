"""The service's results cache (server/experiment_results.py) on a real SQLite file migrated by Alembic and
real simulated track files: warm while nothing changed; recomputed when a body size is entered; dropped
and recomputed in the background when the live hub reports a trial's end, reading only the new track;
a track lost on disk is listed and left out."""

from __future__ import annotations

import shutil

import pytest
from sqlmodel import Session

from controller.config import load_config
from controller.loop import run_unpaced, simulated_trial
from server import db
from server.experiment_results import ResultsCache
from server.live import TelemetryHub
from server.models import BodySize, Experiment, Fish, Trial, utcnow
from tests.support.server_process import wait_for


@pytest.fixture
def setup(tmp_path):
    cfg = load_config(None, {"protocol": {"trial_duration_s": 60.0}})
    data = tmp_path / "data"
    (data / "tracks").mkdir(parents=True)
    url = f"sqlite:///{data / 'tankside.sqlite'}"
    db.upgrade(url)
    engine = db.make_engine(url)
    with Session(engine) as s:
        exp = Experiment(name="cache", control_mode="fixed")
        s.add(exp)
        s.commit()
        s.refresh(exp)
        for k, mode in enumerate(("competent", "fixed", "competent")):
            rel = f"tracks/trial-{k + 1:05d}-{mode}.hdf5"
            run_unpaced(simulated_trial(cfg, mode, k, tmp_path / "sim.hdf5"))
            shutil.move(tmp_path / "sim.hdf5", data / rel)
            f = Fish(tag=f"C{k}")
            s.add(f)
            s.commit()
            s.refresh(f)
            # the third trial is still running: it ends during the test
            s.add(Trial(experiment_id=exp.id, fish_id=f.id, mode=mode, seed=k, track_file=rel,
                        status="completed" if k < 2 else "running", started_at=utcnow()))
        s.commit()
        exp_id = exp.id
    yield cfg, data, engine, exp_id
    engine.dispose()


def test_the_cache_follows_the_database_the_hub_and_the_files(setup):
    cfg, data, engine, exp_id = setup
    cache = ResultsCache(cfg, data)
    cache.get_engine = lambda: engine
    with Session(engine) as s:
        exp = s.get(Experiment, exp_id)
        res = cache.get(s, exp, ("completed", "stopped"))[2]
        assert res["N"] == {"competent": 1, "fixed": 1} and cache.computed == 1 and cache.extracts.reads == 2
        assert cache.get(s, exp, ("completed", "stopped"))[2] is res and cache.computed == 1  # warm

        s.add(BodySize(fish_id=1, standard_length_mm=27.0))  # entered after the trial
        s.commit()
        res = cache.get(s, exp, ("completed", "stopped"))[2]
        assert cache.computed == 2 and res["trials"][0]["body_size_mm"] == 27.0
        assert cache.extracts.reads == 2  # the tracks were not read again

        t = s.get(Trial, 3)
        t.status, t.ended_at = "completed", utcnow()
        s.add(t)
        s.commit()

    hub = TelemetryHub()
    hub.trial_subscribers.append(cache.trial_changed)
    hub.publish_trial({"id": 3, "experiment_id": exp_id, "status": "running"})  # not an end: nothing happens
    assert cache.computed == 2
    hub.publish_trial({"id": 3, "experiment_id": exp_id, "status": "completed"})
    wait_for(lambda: cache.computed == 3, 20, "the recompute after the trial ended")
    assert cache.extracts.reads == 3  # only the new track was read
    with Session(engine) as s:
        exp = s.get(Experiment, exp_id)
        res = cache.get(s, exp, ("completed", "stopped"))[2]
        assert cache.computed == 3 and res["N"] == {"competent": 2, "fixed": 1}

        (data / "tracks" / "trial-00002-fixed.hdf5").unlink()
        res = cache.get(s, exp, ("completed", "stopped"))[2]
        assert res["N"] == {"competent": 2, "fixed": 0}
        assert res["left_out"] == [{"trial_id": 2, "status": "completed",
                                    "reason": "the track file is missing: trial-00002-fixed.hdf5"}]
        assert res["comparison"]["follow_mean_s"]["missing"].endswith("for fixed")
