"""A full disk under the track files, through a real service: the trial goes on with its steps in memory,
the live state says the disk is full and how much track waits, and once the disk takes them again every
step is in the file; if the disk is still full at the trial's end, the trial ends with one clear line, its
status, events and summary are stored, and the track file reads back up to the time the line names.

The disk is tests/support/faults/full_disk.c preloaded into the service (and its trial workers): writes to the
data folder's tracks/ answer ENOSPC while the test's flag file exists; the database, one folder up, is not
affected. (The database on a full disk: tests/server/test_faults.py.)
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np
import pytest

from controller.tracks import read_track
from tests.support.faults import build_full_disk, full_disk_env
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = [pytest.mark.integration, pytest.mark.slow]  # starts a real `tankside serve` process; about 30 s, mostly waiting on a full disk

SPEED = 10.0  # 10 x real time: a 120 s trial takes about 13 s of the test's time
DT_S = 0.04


@pytest.fixture(scope="module")
def full_disk_library(tmp_path_factory) -> Path:
    return build_full_disk(tmp_path_factory.mktemp("full-disk-lib"))


class TracksDisk:
    """The service's tracks/ folder on a "disk" the test fills (flag file present) and frees."""

    def __init__(self, tmp_path: Path, lib: Path) -> None:
        self.data = tmp_path / "data"
        self.tracks = self.data / "tracks"
        self.tracks.mkdir(parents=True)  # the layer resolves the folder when the service starts
        self.flag = tmp_path / "tracks-disk-full"
        self.env = full_disk_env(lib, self.tracks, self.flag)

    def fill(self) -> None:
        self.flag.touch()

    def free(self) -> None:
        self.flag.unlink(missing_ok=True)


@pytest.fixture
def disk(tmp_path, full_disk_library):
    d = TracksDisk(tmp_path, full_disk_library)
    try:
        yield d
    finally:
        d.free()


def _server(tmp_path: Path, disk: TracksDisk) -> ServerProcess:
    cfg = fast_config(tmp_path, lid_prompt_after_s=3.0, box_prompt_after_s=3.0)
    return ServerProcess(disk.data, config=cfg, speed=SPEED, env=disk.env)


def _one_trial(c, duration_s: float) -> dict:
    f = c.register_fish(unique("disk"))
    e = c.create_experiment(unique("disk-exp"), "fixed", trial_duration_s=duration_s)
    return c.queue_trial(e["id"], fish_id=f["id"])


def _in_trial(c, after_s: float) -> dict:
    return wait_for(lambda: (lambda s: s if ((s["last"] or {}).get("trial_time_s") or 0) > after_s else None)(c.live()),
                    60, f"trial time {after_s} s")


def _track_state(c) -> dict | None:
    return (c.live()["health"] or {}).get("track")


def _no_gap(track, duration_s: float) -> None:
    """Every step from the first to the end of the trial, one dt apart."""
    t_s = track.tankside["t_s"]
    np.testing.assert_allclose(t_s, np.arange(len(t_s)) * DT_S, atol=1e-9)
    trial = track.tankside["trial_time_s"]
    assert trial[-1] == pytest.approx(duration_s, abs=1e-6)
    assert track.attrs["num_frames"] == len(t_s) == track.n_steps


def test_a_disk_full_for_seconds_mid_trial_loses_no_step(tmp_path, disk):
    with _server(tmp_path, disk) as srv, srv.client() as c:
        a = _one_trial(c, duration_s=120.0)  # 5 s of the test's time full, ~7 s left to write the backlog
        c.start(a["id"])
        _in_trial(c, 5.0)
        disk.fill()
        t0 = time.monotonic()
        seen = wait_for(lambda: _track_state(c), 10, "the full disk in the live state")
        assert seen["problem"] == f"the data disk is full (No space left on device) at {disk.tracks}"
        assert re.fullmatch(r"the data disk is full \(No space left on device\): [0-9.]+ s of track waiting "
                            r"to be written", seen["text"]), seen["text"]
        assert seen["written_up_to_s"] > 0 and seen["limit_s"] == 300.0 and seen["failure"] is None
        assert c.live()["running"]  # the trial goes on
        assert c.health()["track_disk"]["problem"] == seen["problem"]  # what a lab's monitoring polls
        time.sleep(max(0.0, 5.0 - (time.monotonic() - t0)))
        grown = _track_state(c)
        assert grown["backlog_s"] > seen["backlog_s"] and grown["backlog_s"] > 20  # 5 s at 10 x real time
        disk.free()
        wait_for(lambda: _track_state(c) is None, 10, "the backlog written")
        assert c.health()["track_disk"] is None
        done = c.wait(a["id"], timeout_s=60)
    assert done["status"] == "completed", done["end_reason"]
    assert done["summary"] is not None and done["summary"]["duration_s"] == pytest.approx(120.0)
    disk_events = [e["text"] for e in done["events"] if e["type"] == "disk"]
    assert len(disk_events) == 2, disk_events
    assert disk_events[0].startswith("the data disk is full (No space left on device)")
    assert disk_events[1].startswith("the data disk takes the track again")
    track = read_track(next(disk.tracks.glob(f"trial-{a['id']:05d}-*.hdf5")))
    _no_gap(track, 120.0)
    assert track.summary is not None
    assert not list(disk.tracks.glob(".*space-probe"))


def test_a_disk_still_full_at_the_end_ends_the_trial_with_one_clear_line(tmp_path, disk):
    with _server(tmp_path, disk) as srv, srv.client() as c:
        a = _one_trial(c, duration_s=30.0)
        c.start(a["id"])
        _in_trial(c, 12.0)  # the trial's first seconds are in the file (flushed every second of wall time)
        disk.fill()
        done = c.wait(a["id"], timeout_s=60)
        reason = done["end_reason"]
        m = re.fullmatch(rf"the data disk is full \(No space left on device\) at {re.escape(str(disk.tracks))}: "
                         r"the track file holds the trial up to t = ([0-9.]+) s", reason)
        assert m, reason
        upto_s = float(m.group(1))
        assert done["status"] == "interrupted" and done["ended_at"]
        # the summary from memory: the whole trial, not just what the file holds
        assert done["summary"] is not None and done["summary"]["duration_s"] == pytest.approx(30.0)
        types = [e["type"] for e in done["events"]]
        assert "disk" in types and [e for e in done["events"] if e["type"] == "stage" and "ended" in e["text"]]
        assert c.health()["running_trial_id"] is None
        # the tank takes the next trial once the disk has room again
        disk.free()
        b = _one_trial(c, duration_s=20.0)
        c.start(b["id"])
        assert c.wait(b["id"], timeout_s=60)["status"] == "completed"
    track = read_track(next(disk.tracks.glob(f"trial-{a['id']:05d}-*.hdf5")))
    assert track.n_steps > 0 and track.tankside["t_s"][-1] == pytest.approx(upto_s, abs=1e-6)
    np.testing.assert_allclose(track.tankside["t_s"], np.arange(track.n_steps) * DT_S, atol=1e-9)


def test_an_end_reason_is_one_line_and_keeps_its_start_and_its_end():
    from controller.pacing import error_line
    from server.tank.end import END_REASON_MAX, fit_reason

    # HDF5's messages span lines (ctime's newline): the worker sends the whole message in one line
    err = OSError(5, "Can't write data (file write failed: time = Tue Dec 15 07:31:43 2026\n, filename = "
                     "'/data/tracks/trial-00001-fixed.hdf5', errno = 5, error message = 'Input/output error')")
    line = error_line(err)
    assert "\n" not in line and line.startswith("OSError: [Errno 5] Can't write data")
    assert "2026 , filename = '/data/tracks/trial-00001-fixed.hdf5'" in line and line.endswith("'Input/output error')")
    # a reason longer than its column keeps the exception and the words that say why
    long = f"the controller failed: {line[:-1]}, " + "buf = 0x55cc695462c0, " * 30 + "error message = 'Input/output error')"
    fitted = fit_reason(long)
    assert len(fitted) == END_REASON_MAX and " … " in fitted
    assert fitted.startswith("the controller failed: OSError: [Errno 5]") and fitted.endswith("'Input/output error')")
    assert fit_reason("completed") == "completed"
