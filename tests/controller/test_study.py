"""In-silico studies (controller/study.py) and in-memory summaries (controller/memory_track.py)."""

from __future__ import annotations

import pytest

from controller.config import load_config
from controller.insilico import TrialSpec, run_trial
from controller.study import plan_study, run_study, with_reference
from tests.support.server_process import fast_config

pytestmark = pytest.mark.slow  # `tankside study` end to end


@pytest.fixture()
def cfg(tmp_path):
    return load_config(fast_config(tmp_path, trial_duration_s=40.0))


@pytest.mark.parametrize("mode, seed", [("competent", 3), ("random", 4), ("fixed", 11)])
def test_summary_from_memory_equals_the_track_files(cfg, tmp_path, mode, seed):
    mem = run_trial(cfg, TrialSpec(0, mode, seed, None), series=True, engine="python")
    disk = run_trial(cfg, TrialSpec(0, mode, seed, str(tmp_path / "t.hdf5")), series=True)
    assert mem == disk
    assert mem["summary"]["approach_count"] >= 1 and sum(mem["series"]["carefulness_counts"]) > 0


def test_plan_pretrials_then_new_fish_alternating():
    pre, exp = plan_study(2, 5, 3, 10)
    assert [(s.mode, s.seed) for s in pre] == [("competent", 10), ("competent", 11), ("competent", 12)]
    assert [s.mode for s in exp] == ["competent", "random"] * 2 + ["competent"]
    assert [s.seed for s in exp] == [13, 14, 15, 16, 17]


def test_reference_from_pretrials_sets_the_controls(cfg):
    study = run_study(cfg, 1, 4, pretrials=2, seed=5)
    pre = study["pretrial_results"]
    assert study["reference"]["source"] == "pretrials"
    assert study["reference"]["mean"] == pytest.approx(pre["reference_mean"])
    assert sum(study["reference"]["distribution"]) == pytest.approx(1.0)
    res = study["results"]
    assert res["N"] == {"competent": 2, "fixed": 2}
    fixed = [t for t in res["trials"] if t["mode"] == "fixed"]
    # the fixed mode approaches with the pre-trials' mean carefulness
    assert all(t["carefulness_mean"] == pytest.approx(pre["reference_mean"]) for t in fixed)
    assert "text" in res["comparison"]["follow_mean_s"]


def test_no_pretrials_keeps_the_configured_reference(cfg):
    assert with_reference(cfg, None, None) is cfg
    study = run_study(cfg, 3, 2, pretrials=0, seed=1)
    assert study["reference"]["source"] == "configuration" and study["pretrial_results"] is None
    assert study["reference"]["mean"] == cfg.carefulness.fixed_value
    assert study["results"]["N"] == {"competent": 1, "inverse": 1}


def test_study_command_writes_the_experiment_report(tmp_path):
    import json
    import subprocess
    import sys

    page = tmp_path / "study.html"
    out = subprocess.run([sys.executable, "-m", "server.cli", "study", "--experiment", "2", "--fish", "4",
                          "--pretrials", "2", "--duration", "30", "--workers", "1", "--json", "--report", str(page),
                          "--config", str(fast_config(tmp_path))], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    study = json.loads(out.stdout)
    assert "records" not in study and study["control"] == "random"
    html = page.read_text()
    assert html.startswith("<!doctype html") or "<html" in html[:200]
    assert "random" in html and (tmp_path / "trials.csv").exists() and (tmp_path / "follow.svg").exists()
