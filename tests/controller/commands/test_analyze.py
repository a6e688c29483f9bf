"""`tankside analyze` as a user runs it: a real subprocess on good and bad files."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from controller.trial_log import Phase, Stage, StepRow
from controller.tracks import TrackWriter
from controller.world import Pose
from tests.support.reference_data import real_data, robot_trial_reference, write_stand_in_robot_trial


def _tankside(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "server.cli", *args], capture_output=True, text=True,
                          timeout=120)


def _good(path: Path) -> Path:
    """A 12 s trial: 2 s approach then 10 s of lead with O = 0.8 -> one episode [2, 12] touching the end."""
    w = TrackWriter(path, fish_names=["fish_1"], robot_name="robot_1", dt_s=0.04, attrs={"mode": "fixed"})
    for i in range(300):
        phase = Phase.APPROACH if i < 50 else Phase.LEAD
        w.append(StepRow(i, i * 0.04, Stage.TRIAL, phase, [Pose(0.1 * i, 0, 0)], Pose(0.1 * i + 5, 0, 0),
                            None, 0.528, 0.4, 0.8 if i >= 50 else 0.2, trial_time_s=i * 0.04))
    w.close()
    return path


def test_good_and_bad_files(tmp_path):
    good = _good(tmp_path / "good.hdf5")
    text = tmp_path / "notes.hdf5"
    text.write_text("not a track\n")
    cut = tmp_path / "cut.hdf5"
    cut.write_bytes(good.read_bytes()[:3000])
    missing = tmp_path / "missing.hdf5"
    r = _tankside("analyze", str(missing), str(good), str(text), str(cut), "--json")
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 3 and "Traceback" not in r.stderr
    assert str(missing) in lines[0] and "no such file" in lines[0]
    assert str(text) in lines[1] and "not an HDF5" in lines[1]
    assert str(cut) in lines[2]
    out = json.loads(r.stdout)
    assert isinstance(out, list) and len(out) == 1
    s = out[0]
    assert s["file"] == str(good) and s["mode"] == "fixed"
    assert s["follow_episodes"] == [[2.0, 12.0]] and s["approach_count"] == 1
    assert s["carefulness_mean"] == pytest.approx(0.528)


def test_text_table_and_success(tmp_path):
    good = _good(tmp_path / "good.hdf5")
    r = _tankside("analyze", str(good))
    assert r.returncode == 0 and r.stderr == ""
    head, row = r.stdout.splitlines()[:2]
    assert head.split()[:2] == ["file", "mode"] and row.split()[:2] == ["good.hdf5", "fixed"]
    assert "follow episodes (s) 2.0-12.0" in r.stdout


def test_bad_config_is_one_line(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text("[analysis]\nfollow_treshold = 0.5\n")
    r = _tankside("analyze", str(_good(tmp_path / "g.hdf5")), "--config", str(cfg))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert "analysis.follow_treshold" in r.stderr


def test_real_robot_trial_says_every_frame_lead(tmp_path):
    """The RoboFish lab's robot trial if it is next to the checkout, else a stand-in in its layout."""
    files = real_data("robot-trials")
    ref = robot_trial_reference()
    p = files[0] if files else write_stand_in_robot_trial(tmp_path / ref["file"]["name"], ref)
    r = _tankside("analyze", str(p), "--json")
    assert r.returncode == 0, r.stderr
    (s,) = json.loads(r.stdout)
    assert "no phase information: every frame taken as lead" in s["notes"]
