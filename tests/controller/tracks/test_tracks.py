"""Track files (docs/method.md §10): round trip, the real files (or stand-ins in their layout), crash safety, bad
files."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import textwrap
import time

import h5py
import numpy as np
import pytest

from controller.trial_log import PHASE_NAMES, STAGE_NAMES, Event, Phase, Stage, StepRow
from controller.tracks import TrackError, TrackWriter, read_track
from controller.world import Pose
from tests.support.reference_data import (live_pairs_reference, real_data, robot_trial_reference, write_stand_in_pair,
                                  write_stand_in_robot_trial)



def _rec(i: int, *, fish_lost: bool = False, robot_lost: bool = False, target=(1.5, -2.5)) -> StepRow:
    return StepRow(
        step=i,
        t_s=i * 0.04,
        stage=Stage.TRIAL if i >= 2 else Stage.EMERGENCE,
        phase=Phase.LEAD if i % 2 else Phase.APPROACH,
        fish=[None if fish_lost else Pose(float(i), -float(i), 0.5 * i), Pose(10.0, 20.0, math.pi)],
        robot=None if robot_lost else Pose(3.0, 4.0, -math.pi / 2),
        target_cm=target,
        carefulness=0.1 * i,
        avoidance_score=0.5 + 0.01 * i,
        follow_score=0.25,
        quality=0.9,
        truth_fish=[Pose(float(i) + 0.5, 0.0, 0.0), Pose(0.0, 0.0, 0.0)],
        truth_robot=Pose(3.25, 4.0, 0.0),
        trial_time_s=(i - 2) * 0.04 if i >= 2 else None,
    )


def test_round_trip_with_nan_events_attrs_and_truth(tmp_path):
    path = tmp_path / "trial.hdf5"
    w = TrackWriter(path, fish_names=["fish_1", "fish_2"], robot_name="robot_1", dt_s=0.04,
                    attrs={"mode": "competent", "seed": 7, "config": "[metrics]\nfollow_beta = 0.005\n",
                           "seeds": {"guppy": 3, "world": 4}},
                    truth=True)
    w.append(_rec(0))
    w.append(_rec(1, fish_lost=True, target=None))
    w.add_event(Event(0.04, "phase", "approach -> lead: fish within 12 cm for 2 s"))
    w.append(_rec(2, robot_lost=True))
    w.set_attr("body_length_mm", 21.5)
    w.add_event(Event(0.08, "note", "ünïcode ok"))
    w.close(summary={"mode": "competent", "follow_episodes": [[0.0, 8.0]], "carefulness_mean": None})

    t = read_track(path)
    assert t.frequency_hz == 25.0 and t.dt_s == pytest.approx(0.04) and t.n_steps == 3
    assert [e.name for e in t.fish] == ["fish_1", "fish_2"] and t.robot.name == "robot_1"
    f1 = t.entities["fish_1"]
    assert f1.positions[0].tolist() == [0.0, 0.0] and f1.positions[2].tolist() == [2.0, -2.0]
    assert np.isnan(f1.positions[1]).all() and np.isnan(f1.orientations[1]).all()
    # heading 0.5 rad at step 1 is lost; step 2 has heading 1.0 rad -> (cos 1, sin 1)
    np.testing.assert_allclose(f1.orientations[2], [math.cos(1.0), math.sin(1.0)], rtol=1e-6)
    np.testing.assert_allclose(t.entities["fish_2"].orientations[0], [-1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(t.robot.orientations[0], [0.0, -1.0], atol=1e-6)
    assert np.isnan(t.robot.positions[2]).all()
    ts = t.tankside
    assert ts["phase"].dtype == np.int8 and ts["phase"].tolist() == [1, 2, 1]
    assert ts["stage"].tolist() == [1, 1, 2]
    assert t.value_names["phase"] == PHASE_NAMES and t.value_names["stage"] == STAGE_NAMES
    np.testing.assert_allclose(ts["carefulness"], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(ts["avoidance_score"], [0.5, 0.51, 0.52])
    assert np.isnan(ts["robot_target"][1]).all() and ts["robot_target"][0].tolist() == [1.5, -2.5]
    assert np.isnan(ts["trial_time_s"][:2]).all() and ts["trial_time_s"][2] == 0.0
    np.testing.assert_allclose(ts["t_s"], [0.0, 0.04, 0.08])
    assert t.truth["fish_1"].positions[:, 0].tolist() == [0.5, 1.5, 2.5]
    assert t.truth["robot_1"].positions[0].tolist() == [3.25, 4.0]
    assert [(e.t_s, e.type, e.text) for e in t.events] == [
        (0.04, "phase", "approach -> lead: fish within 12 cm for 2 s"), (0.08, "note", "ünïcode ok")]
    assert t.params["mode"] == "competent" and t.params["seed"] == 7
    assert t.params["seeds"] == {"guppy": 3, "world": 4} and t.params["body_length_mm"] == 21.5
    assert t.params["config"].startswith("[metrics]") and "software_version" in t.params
    assert t.summary["follow_episodes"] == [[0.0, 8.0]] and t.summary["carefulness_mean"] is None

    # the file is plain robofish 1.0 for other tools
    with h5py.File(path, "r") as f:
        assert f.attrs["format_version"].tolist() == [1, 0]
        assert f.attrs["world_size_cm"].tolist() == [100.0, 100.0] and int(f.attrs["num_frames"]) == 3
        assert f["samplings"].attrs["default"] == "25 hz"
        assert float(f["samplings/25 hz"].attrs["frequency_hz"]) == 25.0
        assert f["entities/fish_1"].attrs["category"] == "fish"
        assert f["entities/robot_1"].attrs["category"] == "robot"
        assert f["entities/fish_1/positions"].dtype == np.float32
        assert f["tankside"].attrs["mode"] == "competent"


def test_many_flushes_keep_order(tmp_path):
    path = tmp_path / "t.hdf5"
    w = TrackWriter(path, fish_names=["f"], robot_name=None, dt_s=0.05, attrs={}, flush_interval_s=0.0)
    for i in range(50):  # interval 0 -> one flush per step
        w.append(_rec(i))
        w.add_event(Event(i * 0.05, "note", str(i)))
    w.close()
    t = read_track(path)
    assert t.frequency_hz == 20.0 and t.robot is None and t.n_steps == 50
    assert t.fish[0].positions[:, 0].tolist() == list(range(50))
    assert [e.text for e in t.events] == [str(i) for i in range(50)]
    assert t.summary is None and t.truth is None


def test_real_live_pairs_load(tmp_path):
    """The RoboFish lab's live-pair files if they are next to the checkout, else stand-ins in their layout."""
    files = real_data("live-pairs")
    if not files:
        ref = live_pairs_reference()
        files = [write_stand_in_pair(tmp_path / lay["name"], lay, ref, k) for k, lay in enumerate(ref["files"])]
    assert len(files) == 8
    for p in files:
        t = read_track(p)
        assert t.frequency_hz == 25.0 and t.n_steps == 8990
        assert [e.name for e in t.fish] == ["1", "2"] and t.robot is None and t.tankside is None
        assert t.fish[0].positions.shape == (8990, 2)
        # unit vectors (a few interpolated frames in these files are a little shorter)
        assert np.median(np.hypot(*t.fish[0].orientations.T)) == pytest.approx(1.0, abs=1e-3)


def test_real_robot_trial_loads(tmp_path):
    files = real_data("robot-trials")
    ref = robot_trial_reference()
    p = files[0] if files else write_stand_in_robot_trial(tmp_path / ref["file"]["name"], ref)
    t = read_track(p)
    assert t.frequency_hz == 20.0 and t.dt_s == pytest.approx(0.05) and t.n_steps == 13376
    assert [e.name for e in t.fish] == ["fish_1"] and t.robot.name == "robot_1"
    assert t.tankside is None and t.events == [] and t.params == {}
    assert np.isfinite(t.robot.positions).all()


_CHILD = textwrap.dedent("""
    import sys, time
    from controller.trial_log import Event, Phase, Stage, StepRow
    from controller.tracks import TrackWriter
    from controller.world import Pose
    w = TrackWriter(sys.argv[1], fish_names=["fish_1"], robot_name="robot_1", dt_s=0.04,
                    attrs={"mode": "fixed"}, truth=True, flush_interval_s=0.1)
    i = 0
    last = -1
    while True:
        w.append(StepRow(i, i * 0.04, Stage.TRIAL, Phase.LEAD, [Pose(i * 0.5, 1.0, 0.0)], Pose(0.0, 0.0, 0.0),
                            (1.0, 2.0), 0.5, 0.5, 0.5, 1.0, [Pose(0.0, 0.0, 0.0)], Pose(0.0, 0.0, 0.0), i * 0.04))
        if i % 10 == 0:
            w.add_event(Event(i * 0.04, "note", str(i)))
        if w.n_written != last:
            last = w.n_written
            print(last, flush=True)
        i += 1
        time.sleep(0.001)
""")


def test_sigkill_mid_write_leaves_a_readable_file(tmp_path):
    """A writer killed with SIGKILL loses at most the steps since its last flush."""
    path = tmp_path / "crash.hdf5"
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, str(path)], stdout=subprocess.PIPE, text=True)
    flushed = []
    try:
        deadline = time.monotonic() + 30
        while len(flushed) < 8 and time.monotonic() < deadline:  # about 0.8 s of flushes
            line = proc.stdout.readline()
            if not line:
                break
            flushed.append(int(line))
        # while the writer runs (and holds the HDF5 lock), its last flushed state can be read
        live = None
        for _ in range(5):  # a read that lands inside a flush may fail: retry
            try:
                live = read_track(path)
                break
            except TrackError:
                time.sleep(0.01)
        assert live is not None and live.n_steps >= flushed[-1] and live.params["mode"] == "fixed"
        time.sleep(0.05)  # kill it somewhere between two flushes (or inside one)
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=10)
    # the last flush the child reported, and anything it flushed after the report, are on disk
    assert proc.returncode == -signal.SIGKILL and len(flushed) >= 8, flushed
    t = read_track(path)
    n = t.n_steps
    assert n >= flushed[-1] > 0
    np.testing.assert_array_equal(t.fish[0].positions[:, 0], np.arange(n) * 0.5)
    assert len(t.tankside["t_s"]) == n and len(t.truth["fish_1"].positions) == n
    assert [int(e.text) for e in t.events] == list(range(0, 10 * len(t.events), 10))
    assert t.params["mode"] == "fixed" and t.summary is None


def _one_line(err: TrackError) -> str:
    msg = str(err)
    assert "\n" not in msg and msg
    return msg


def test_bad_files_raise_track_error(tmp_path):
    with pytest.raises(TrackError) as e:
        read_track(tmp_path / "missing.hdf5")
    assert "no such file" in _one_line(e.value)

    text = tmp_path / "notes.hdf5"
    text.write_text("these are not the tracks you are looking for\n")
    with pytest.raises(TrackError) as e:
        read_track(text)
    assert "not an HDF5" in _one_line(e.value)

    with pytest.raises(TrackError) as e:
        read_track(tmp_path)
    _one_line(e.value)

    good = tmp_path / "good.hdf5"
    w = TrackWriter(good, fish_names=["fish_1"], robot_name="robot_1", dt_s=0.04, attrs={})
    for i in range(3000):
        w.append(_rec(i))
    w.close()
    data = good.read_bytes()
    cut = tmp_path / "truncated.hdf5"
    cut.write_bytes(data[: len(data) // 3])
    with pytest.raises(TrackError) as e:
        read_track(cut)
    assert "truncated" in _one_line(e.value) or "damaged" in _one_line(e.value)

    robot_only = tmp_path / "robot_only.hdf5"
    with h5py.File(robot_only, "w") as f:
        g = f.create_group("entities/robot_1")
        g.attrs["category"] = "robot"
        g["positions"] = np.zeros((5, 2), np.float32)
    with pytest.raises(TrackError) as e:
        read_track(robot_only)
    assert "no fish entity" in _one_line(e.value)

    no_entities = tmp_path / "other.hdf5"
    with h5py.File(no_entities, "w") as f:
        f["x"] = np.arange(3)
    with pytest.raises(TrackError) as e:
        read_track(no_entities)
    assert "entities" in _one_line(e.value)


def test_foreign_file_without_sampling_assumes_25_hz(tmp_path):
    p = tmp_path / "bare.hdf5"
    with h5py.File(p, "w") as f:
        g = f.create_group("entities/a")
        g["positions"] = np.zeros((4, 2), np.float32)
        g["orientations"] = np.zeros(4, np.float32)  # headings in rad: another tool's variant
    t = read_track(p)
    assert t.frequency_hz == 25.0 and t.fish[0].category == "fish"
    assert any("25 Hz assumed" in n for n in t.notes)
    np.testing.assert_allclose(t.fish[0].orientations, [[1.0, 0.0]] * 4)


def test_memory_track_is_what_reading_the_written_file_gives(tmp_path):
    from controller.memory_track import MemoryTrack

    attrs = {"mode": "fixed", "seed": 3, "world_size_cm": (100.0, 100.0), "seeds": {"guppy": 1}}
    path = tmp_path / "trial.hdf5"
    w = TrackWriter(path, fish_names=["fish_1", "fish_2"], robot_name="robot_1", dt_s=0.04, attrs=attrs)
    m = MemoryTrack(fish_names=["fish_1", "fish_2"], robot_name="robot_1", dt_s=0.04, attrs=attrs)
    recs = [_rec(0), _rec(1, fish_lost=True, target=None), _rec(2, robot_lost=True), _rec(3, target=(0.1, 1 / 3))]
    for rec in recs:
        w.append(rec)
        m.append(rec)
    for ev in (Event(0.04, "phase", "approach -> lead"), Event(0.08, "note", "ünïcode")):
        w.add_event(ev)
        m.add_event(ev)
    w.close()
    m.close()
    read, kept = read_track(path), m.track()
    assert kept.frequency_hz == read.frequency_hz and kept.events == read.events and kept.params == read.params
    assert list(kept.entities) == list(read.entities)
    for name, e in read.entities.items():
        assert kept.entities[name].category == e.category
        for a, b in ((kept.entities[name].positions, e.positions), (kept.entities[name].orientations, e.orientations)):
            assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), name
    assert set(kept.tankside) == set(read.tankside)
    for key, b in read.tankside.items():
        a = kept.tankside[key]
        assert a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes(), key
    assert kept.value_names == read.value_names
