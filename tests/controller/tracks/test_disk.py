"""The track writer on a full data disk (controller/tracks/writing.py, controller/tracks/disk.py).

A child process writes a track with tests/support/faults/full_disk.c preloaded (its writes to the track's folder
answer ENOSPC while the flag file exists): the steps the disk refuses wait in memory and are written,
every one, once it takes them again; beyond the bound, or at the end with the disk still full, the
writer says so in one line and the file stays readable with every step up to its last flush. Where the
test may mount one, the same on a small tmpfs really filled with zeros.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from controller.tracks import read_track
from tests.support.faults import build_full_disk, full_disk_env

REPO = Path(__file__).resolve().parents[3]
DT_S = 0.04

# Runs in the child: the writer, the disk filled and freed by the flag file, the results as JSON.
CHILD = textwrap.dedent("""
    import json, os, shutil, sys
    from pathlib import Path
    from controller.trial_log import Event, Phase, Stage, StepRow
    from controller.tracks import TrackWriter
    from controller.world import Pose

    disk, flag, out = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])

    def rec(i):
        return StepRow(i, i * 0.04, Stage.TRIAL, Phase.LEAD, [Pose(0.5 * i, 2.0, 0.1)], Pose(3.0, 4.0, 0.2),
                          (1.0, 2.0), 0.5, 0.1, 0.2, truth_fish=[Pose(1.0, 2.0, 0.0)], truth_robot=Pose(3.0, 4.0, 0.0),
                          trial_time_s=i * 0.04)

    def writer(name, limit_s):
        return TrackWriter(disk / name, fish_names=["fish_1"], robot_name="robot_1", dt_s=0.04,
                           attrs={"mode": "fixed"}, truth=True, flush_interval_s=0.0, retry_interval_s=0.0,
                           backlog_limit_s=limit_s)

    res = {}
    # 1. full for 50 steps, then free: nothing lost
    w = writer("freed.hdf5", 300.0)
    for i in range(25):
        w.append(rec(i))
    flag.touch()
    for i in range(25, 75):
        w.append(rec(i))
    w.add_event(Event(2.0, "note", "while the disk is full"))
    w.append(rec(75))
    res["full"] = {"state": w.storage_state(), "news": w.take_news(), "n_written": w.n_written,
                   "failure": w.failure}
    shutil.copy(disk / "freed.hdf5", out / "during.hdf5")  # the file as the full disk holds it
    flag.unlink()
    w.append(rec(76))
    res["freed"] = {"state": w.storage_state(), "news": w.take_news(), "n_written": w.n_written}
    w.close()
    # 2. full beyond the bound and at the end: the writer gives up in one line, the file stays readable
    w = writer("ended.hdf5", 1.0)
    for i in range(25):
        w.append(rec(i))
    flag.touch()
    for i in range(25, 51):
        w.append(rec(i))
    res["over"] = {"failure": w.failure, "backlog_s": w.backlog_s}
    w.add_event(Event(1.9, "note", "the last event"))
    w.close({"summary": 1})
    t = w.unwritten_track
    res["ended"] = {"failure": w.failure, "problem": w.disk_problem, "n_steps": t.n_steps,
                    "x": t.entities["fish_1"].positions[:, 0].tolist(), "t_s": t.tankside["t_s"].tolist(),
                    "events": [e.text for e in t.events]}
    print(json.dumps(res))
""")


# The disk fills in the instant between the writer's probe and its HDF5 flush: the probe is made to pass
# once while the layer refuses the writes (the only way to land a write failure inside HDF5 on purpose).
CHILD_RACE = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from controller.trial_log import Event, Phase, Stage, StepRow
    from controller.tracks import TrackWriter, writing
    from controller.world import Pose

    disk, flag = Path(sys.argv[1]), Path(sys.argv[2])

    def rec(i):
        return StepRow(i, i * 0.04, Stage.TRIAL, Phase.LEAD, [Pose(0.5 * i, 2.0, 0.1)], Pose(3.0, 4.0, 0.2),
                          (1.0, 2.0), 0.5, 0.1, 0.2, trial_time_s=i * 0.04)

    w = TrackWriter(disk / "race.hdf5", fish_names=["fish_1"], robot_name="robot_1", dt_s=0.04,
                    attrs={"mode": "fixed"}, flush_interval_s=0.0, retry_interval_s=0.0)
    for i in range(25):
        w.append(rec(i))
    probe = writing.disk_takes
    writing.disk_takes = lambda path, nbytes: None  # the probe passed ...
    flag.touch()  # ... and then the disk filled
    w.add_event(Event(1.0, "note", "in the failed flush"))
    w.append(rec(25))
    res = {"failed_inside_hdf5": w.disk_problem, "n_written": w.n_written}
    writing.disk_takes = probe
    for i in range(26, 60):
        w.append(rec(i))
    res["still_full"] = w.disk_problem
    flag.unlink()
    w.append(rec(60))
    res["freed"] = {"problem": w.disk_problem, "n_written": w.n_written}
    w.close()
    print(json.dumps(res))
""")


# A whole simulated trial (controller.loop) whose disk fills after 10 s and stays full: beyond the writer's
# bound (2 s here) the trial ends, failed, with the writer's reason; its summary covers every step.
CHILD_TRIAL = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    from controller.config import TanksideConfig
    from controller.loop import simulated_trial

    disk, flag = Path(sys.argv[1]), Path(sys.argv[2])
    cfg = TanksideConfig()
    run = simulated_trial(cfg, "fixed", 7, disk / "trial.hdf5")
    run.writer.flush_interval_s = run.writer.retry_interval_s = 0.0
    run.writer.backlog_limit_s = 2.0
    while not run.done:
        if run.step_index == 250:  # t = 10 s
            flag.touch()
        run.step()
    summary = run.finish()
    print(json.dumps({"status": str(run.status), "detail": run.end_detail, "steps": run.step_index,
                      "file_duration_s": summary["file_duration_s"],
                      "events": [[e.type, e.text] for e in run.events if e.type in ("disk", "stage")]}))
""")


@pytest.fixture(scope="module")
def full_disk_library(tmp_path_factory) -> Path:
    return build_full_disk(tmp_path_factory.mktemp("full-disk-lib"))


def run_child(code: str, library: Path, disk: Path, flag: Path, *args: Path, timeout_s: float = 60.0) -> dict:
    """Run ``code`` in a child Python with the full-disk layer on ``disk`` (switched by ``flag``); its last
    stdout line, as JSON."""
    env = {**os.environ, **full_disk_env(library, disk, flag), "PYTHONPATH": str(REPO)}
    r = subprocess.run([sys.executable, "-c", code, str(disk), str(flag), *map(str, args)], env=env,
                       capture_output=True, text=True, timeout=timeout_s, cwd=REPO)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.strip().splitlines()[-1])


def test_the_writer_keeps_refused_steps_in_memory_and_writes_them_once_the_disk_takes_them(tmp_path,
                                                                                         full_disk_library):
    disk, flag, out = tmp_path / "tracks", tmp_path / "disk-full", tmp_path / "out"
    disk.mkdir()
    out.mkdir()
    res = run_child(CHILD, full_disk_library, disk, flag, out)
    full_msg = f"the data disk is full (No space left on device) at {disk}"

    # while full: 51 steps wait (2.04 s of track), the file holds steps 0..24 (t = 0.96 s) and reads back
    full = res["full"]
    assert full["n_written"] == 25 and full["failure"] is None
    assert full["state"]["problem"] == full_msg
    assert full["state"]["backlog_s"] == pytest.approx(51 * DT_S)
    assert full["state"]["written_up_to_s"] == pytest.approx(0.96)
    assert full["state"]["text"] == "the data disk is full (No space left on device): 2.0 s of track waiting to be written"
    assert full["news"].startswith(full_msg) and "up to t = 0.96 s" in full["news"]
    during = read_track(out / "during.hdf5")
    assert during.n_steps == 25 and during.notes == []

    # freed: everything written, in order, no gap
    freed = res["freed"]
    assert freed["state"] is None and freed["n_written"] == 77
    assert freed["news"] == "the data disk takes the track again: written up to t = 3.04 s"
    t = read_track(disk / "freed.hdf5")
    assert t.n_steps == 77 and t.notes == []
    np.testing.assert_allclose(t.tankside["t_s"], np.arange(77) * DT_S)
    np.testing.assert_allclose(t.entities["fish_1"].positions[:, 0], 0.5 * np.arange(77))
    assert [e.text for e in t.events] == ["while the disk is full"]
    assert t.attrs["num_frames"] == 77

    # over the bound (1 s here) the writer gives up; at close the disk is still full
    want = f"{full_msg}: the track file holds the trial up to t = 0.96 s"
    assert res["over"]["failure"] == want and res["over"]["backlog_s"] > 1.0
    ended = res["ended"]
    assert ended["failure"] == want and ended["problem"] == full_msg
    # every step is in memory (the file's 25 and the 26 refused), with the event the disk refused
    assert ended["n_steps"] == 51
    np.testing.assert_allclose(ended["x"], 0.5 * np.arange(51), rtol=1e-6)
    np.testing.assert_allclose(ended["t_s"], np.arange(51) * DT_S)
    assert ended["events"] == ["the last event"]
    # and the file, closed as its last flush left it, reads back up to t = 0.96 s
    t = read_track(disk / "ended.hdf5")
    assert t.n_steps == 25 and t.tankside["t_s"][-1] == pytest.approx(0.96)
    assert not list(disk.glob(".*space-probe"))  # the disk's probe leaves nothing behind


def test_a_flush_that_fails_inside_hdf5_is_written_again_after_the_file_is_reopened(tmp_path, full_disk_library):
    disk, flag = tmp_path / "tracks", tmp_path / "disk-full"
    disk.mkdir()
    res = run_child(CHILD_RACE, full_disk_library, disk, flag)
    full_msg = f"the data disk is full (No space left on device) at {disk}"
    assert res["failed_inside_hdf5"] == full_msg and res["n_written"] == 25
    assert res["still_full"] == full_msg
    assert res["freed"] == {"problem": None, "n_written": 61}
    t = read_track(disk / "race.hdf5")
    assert t.n_steps == 61 and t.notes == [] and t.attrs["num_frames"] == 61
    np.testing.assert_allclose(t.tankside["t_s"], np.arange(61) * DT_S)
    np.testing.assert_allclose(t.entities["fish_1"].positions[:, 0], 0.5 * np.arange(61))
    assert [e.text for e in t.events] == ["in the failed flush"]


def _rec(i: int):
    from controller.trial_log import Phase, Stage, StepRow
    from controller.world import Pose

    return StepRow(i, i * DT_S, Stage.TRIAL, Phase.LEAD, [Pose(0.5 * i, 2.0, 0.1)], Pose(3.0, 4.0, 0.2), (1.0, 2.0),
                      0.5, 0.1, 0.2, truth_fish=[Pose(1.0, 2.0, 0.0)], truth_robot=Pose(3.0, 4.0, 0.0),
                      trial_time_s=i * DT_S)


@pytest.fixture
def small_tmpfs(tmp_path):
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=8m", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        why = (r.stderr.decode(errors="replace").strip().splitlines() or [f"exit {r.returncode}"])[0]
        pytest.skip(f"cannot mount a tmpfs here ({why}); the preloaded layer covers the full disk")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True)


def test_the_writer_on_a_really_full_tmpfs(small_tmpfs, tmp_path):
    from controller.tracks import TrackWriter

    def fill() -> None:
        with open(small_tmpfs / "filler", "wb") as f:
            try:
                while True:
                    f.write(b"\0" * 65536)
                    f.flush()
            except OSError:
                pass

    w = TrackWriter(small_tmpfs / "t.hdf5", fish_names=["fish_1"], robot_name="robot_1", dt_s=DT_S, attrs={},
                    truth=True, flush_interval_s=0.0, retry_interval_s=0.0)
    n = 0
    for n in range(100):
        w.append(_rec(n))
    fill()
    for n in range(100, 3100):
        w.append(_rec(n))
    assert w.disk_problem == f"the data disk is full (No space left on device) at {small_tmpfs}"
    assert w.n_written == 100 and w.backlog_s == pytest.approx(120.0)
    shutil.copy(small_tmpfs / "t.hdf5", tmp_path / "during.hdf5")
    assert read_track(tmp_path / "during.hdf5").n_steps == 100
    (small_tmpfs / "filler").unlink()
    w.append(_rec(3100))
    assert w.disk_problem is None and w.n_written == 3101
    fill()  # and full again until the end
    for n in range(3101, 3600):
        w.append(_rec(n))
    w.close()
    assert w.failure.endswith(": the track file holds the trial up to t = 124.00 s")
    assert w.unwritten_track.n_steps == 3600
    (small_tmpfs / "filler").unlink()
    t = read_track(small_tmpfs / "t.hdf5")
    assert t.n_steps == 3101 and t.notes == []
    np.testing.assert_allclose(t.tankside["t_s"], np.arange(3101) * DT_S)
    np.testing.assert_allclose(t.entities["fish_1"].positions[:, 0], 0.5 * np.arange(3101))


def test_a_trial_whose_disk_stays_full_ends_failed_with_the_writers_reason(tmp_path, full_disk_library):
    disk, flag = tmp_path / "tracks", tmp_path / "disk-full"
    disk.mkdir()
    res = run_child(CHILD_TRIAL, full_disk_library, disk, flag, timeout_s=120.0)
    want = f"the data disk is full (No space left on device) at {disk}: the track file holds the trial up to t = 9.96 s"
    assert res["status"] == "failed" and res["detail"] == want
    # it ended at the first step beyond the bound: 2 s of track after the last written step
    assert res["steps"] == 250 + round(2.0 / DT_S) + 2
    assert res["file_duration_s"] == pytest.approx(res["steps"] * DT_S)  # the summary: file and memory
    disk_events = [text for kind, text in res["events"] if kind == "disk"]
    assert disk_events[0].startswith(f"the data disk is full (No space left on device) at {disk}: the track waits")
    assert res["events"][-1] == ["stage", f"ended (failed): {want}"]
    t = read_track(disk / "trial.hdf5")
    assert t.n_steps == 250 and t.tankside["t_s"][-1] == pytest.approx(9.96)
