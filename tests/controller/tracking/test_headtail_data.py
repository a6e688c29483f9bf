"""Head and tail on the real robot trial: its fish orientations come from a naive rule (the direction of
motion, frame by frame) and jump by more than 120 degrees over a thousand times in 11 minutes. The
tracker's rule (continuity + hysteresis, controller.tracking.targets.resolve_heading), fed the same body
axis mod pi, keeps the heading steady and still points along the motion when the fish swims.

The RoboFish lab's trial is used when it is next to the checkout; otherwise a stand-in in its layout with
the same naive orientations (a fish that rests and swims, with tracking jitter; tests/support/reference_data.py)."""

from __future__ import annotations

import math

import numpy as np

from controller.tracking.config import TrackingConfig
from controller.tracking.targets import resolve_heading
from tests.support.reference_data import real_data, robot_trial_reference, write_stand_in_robot_trial


def _flips(h: np.ndarray) -> int:
    d = np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)
    return int((d > math.radians(120)).sum())


def test_hysteresis_removes_the_naive_head_tail_flips_of_the_real_trial(tmp_path):
    files = real_data("robot-trials")
    ref = robot_trial_reference()
    path = files[0] if files else write_stand_in_robot_trial(tmp_path / ref["file"]["name"], ref)
    from controller.tracks import read_track

    tr = read_track(path)
    fish = tr.fish[0]
    dt = 1.0 / tr.frequency_hz
    pos = fish.positions.astype(float)
    naive = np.arctan2(fish.orientations[:, 1], fish.orientations[:, 0]).astype(float)
    # what a second-moment tracker measures: the axis, its sense unknown (here: the file's, mod pi)
    axis = np.mod(naive, math.pi)
    tc = TrackingConfig()  # the tracker's defaults: filter gain, minimum speed, flip frames
    g = tc.velocity_gain
    h, vx, vy, fc = float(axis[0]), 0.0, 0.0, 0
    out = [h]
    for k in range(1, len(pos)):
        px, py = pos[k - 1, 0] + vx * dt, pos[k - 1, 1] + vy * dt
        vx += g * (pos[k, 0] - px) / dt
        vy += g * (pos[k, 1] - py) / dt
        h, fc = resolve_heading(float(axis[k]), h, vx, vy, fc, tc.heading_min_speed_cm_s, tc.heading_flip_frames)
        out.append(h)
    out = np.array(out)
    n_naive, n_ours = _flips(naive), _flips(out)
    assert n_naive > 1000
    if files:
        assert n_naive == ref["naive_head_tail_flips"]
    assert n_ours < n_naive / 5
    # where the fish clearly swims (> 5 cm/s over 4 frames, 0.2 s), the heading points along the motion
    v = (pos[4:] - pos[:-4]) / (4 * dt)
    moving = np.hypot(v[:, 0], v[:, 1]) > 5.0
    along = np.cos(out[2:-2] - np.arctan2(v[:, 1], v[:, 0]))[moving] > 0
    assert along.mean() > 0.9
