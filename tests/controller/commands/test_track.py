"""`tankside track`: a video written with cv2.VideoWriter (MJPG .avi) tracked back as a subprocess,
and the bad inputs (one-line message, exit status 2)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from controller.config import TanksideConfig
from controller.sim.camera import DrawnBox, CameraRenderer, DrawnBody

pytestmark = pytest.mark.slow  # videos written and tracked back by subprocesses

RES = 512
N = 150
DT = 0.04
NO_BOX = DrawnBox(False, False, False)


def truth(k: int):
    t = k * DT
    a = 0.5 * t
    fish = (22 * math.cos(a), 22 * math.sin(a), a + math.pi / 2)
    robot = (-15 + 8 * t, -20.0, 0.0)
    return fish, robot


def write_video(path: Path, with_animals: bool = True, n: int = N) -> str:
    cfg = TanksideConfig()
    cam = CameraRenderer(cfg.camera, cfg.tank, resolution_px=RES, seed=2)
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (RES, RES), True)
    assert vw.isOpened()
    for k in range(n):
        f, r = truth(k)
        ents = [DrawnBody(*f, 3.0, "fish"), DrawnBody(*r, 3.5, "robot")] if with_animals else []
        vw.write(cv2.cvtColor(cam.render(ents, NO_BOX), cv2.COLOR_GRAY2BGR))  # a colour video
    vw.release()
    return ";".join(f"{x:.2f},{y:.2f}" for x, y in cam.tank_corners_px())


def tankside(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "server.cli", *args], capture_output=True, text=True,
                          timeout=120)


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    d = tmp_path_factory.mktemp("video")
    corners = write_video(d / "trial.avi")
    return d / "trial.avi", corners


def test_track_a_video_back_into_a_track_file(video, tmp_path):
    from controller.tracks import read_track

    path, corners = video
    out = tmp_path / "tracked.hdf5"
    p = tankside("track", str(path), "--tank-corners", corners, "--fish", "1", "--robot", "--out", str(out))
    assert p.returncode == 0, p.stderr
    assert "0 frames lost" in p.stderr and "tracking [" in p.stderr  # the summary and the progress bar
    tr = read_track(out)
    assert tr.n_steps == N and tr.frequency_hz == pytest.approx(25.0)
    assert len(tr.fish) == 1 and tr.robot is not None
    want_f = np.array([truth(k)[0][:2] for k in range(N)])
    want_r = np.array([truth(k)[1][:2] for k in range(N)])
    ef = np.hypot(*(tr.fish[0].positions - want_f).T)
    er = np.hypot(*(tr.robot.positions - want_r).T)
    assert np.median(ef) < 0.2 and ef.max() < 1.0
    assert np.median(er) < 0.2 and er.max() < 1.0
    # orientations (cos, sin) point along the motion
    h = np.arctan2(tr.fish[0].orientations[:, 1], tr.fish[0].orientations[:, 0])
    want_h = np.array([truth(k)[0][2] for k in range(N)])
    assert np.median(np.abs((h - want_h + np.pi) % (2 * np.pi) - np.pi)) < math.radians(10)
    assert tr.tankside is not None and "quality" in tr.tankside
    # A tracked video has no behaviour phases: analyze takes every frame as lead, as for a foreign file.
    a = tankside("analyze", str(out), "--json")
    assert a.returncode == 0, a.stderr
    assert "no phase information: every frame taken as lead" in json.loads(a.stdout)[0]["notes"]


@pytest.mark.parametrize(
    "corners, words",
    [
        ("10,10;500,10;500,500", "exactly four"),
        ("10,10;500,10;250,100;10,500", "convex"),
        ("10,10;900,10;900,900;10,900", "outside"),
    ],
)
def test_bad_corners(video, tmp_path, corners, words):
    path, _ = video
    p = tankside("track", str(path), "--tank-corners", corners, "--out", str(tmp_path / "x.hdf5"))
    assert p.returncode == 2 and words in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1 and "Traceback" not in p.stderr
    assert not (tmp_path / "x.hdf5").exists()


def test_bad_videos_and_an_empty_tank(tmp_path):
    corners = "18.5,18.5;492.5,18.5;492.5,492.5;18.5,492.5"
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"no video here" * 1000)
    for path, words in [(tmp_path / "missing.avi", "not found"), (junk, "cannot open")]:
        p = tankside("track", str(path), "--tank-corners", corners, "--out", str(tmp_path / "x.hdf5"))
        assert p.returncode == 2 and words in p.stderr and "Traceback" not in p.stderr
    empty = tmp_path / "empty.avi"
    corners = write_video(empty, with_animals=False, n=30)
    p = tankside("track", str(empty), "--tank-corners", corners, "--out", str(tmp_path / "e.hdf5"))
    assert p.returncode == 2 and "no fish found" in p.stderr and "Traceback" not in p.stderr
    assert not (tmp_path / "e.hdf5").exists()
    p = tankside("track", str(empty), "--tank-corners", corners, "--fish", "0", "--out", str(tmp_path / "e.hdf5"))
    assert p.returncode == 2 and "--fish" in p.stderr
