"""The identity tracker on scripted scenes rendered by the simulated camera: crossings, contacts
(fish-fish and fish-replica), head and tail, misses, the robot prior, ROI mode and bad frames."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.config import TanksideConfig
from controller.sim.camera import DrawnBox, CameraRenderer, DrawnBody
from controller.tracking.background import BackgroundModel
from controller.tracking.calibration import Calibration
from controller.tracking.tracker import Q_LOST, Q_MEASURED, Q_PREDICTED, FrameError, Tracker

DT = 0.04
NO_BOX = DrawnBox(False, False, False)


class Rig:
    """Renderer + calibration + empty-tank background + tracker, as TrackedWorld sets them up."""

    def __init__(self, fish_lengths=(3.0,), robot_length=3.5, res=768, seed=0, **tracking):
        cfg = TanksideConfig()
        self.cam = CameraRenderer(cfg.camera, cfg.tank, resolution_px=res, seed=seed)
        self.cal = Calibration(self.cam.tank_corners_px())
        tc = cfg.tracking.model_copy(update=tracking)
        bg = BackgroundModel.from_frames([self.cam.render([], NO_BOX) for _ in range(8)],
                                         rate=tc.background_rate, stripes=tc.background_stripes)
        self.tracker = Tracker(tc, self.cal, bg, fish_lengths_cm=list(fish_lengths), robot_length_cm=robot_length)
        self.fish_lengths = list(fish_lengths)
        self.robot_length = robot_length
        self.k = 0

    def step(self, fish, robot=None, *, hide=(), prior=None, labels=None):
        """fish: list of (x, y, heading); robot: (x, y, heading) or None. ``hide``: fish indices not drawn."""
        ents = [DrawnBody(x, y, h, L, "fish") for i, ((x, y, h), L) in enumerate(zip(fish, self.fish_lengths))
                if i not in hide]
        if robot is not None:
            ents.append(DrawnBody(*robot, self.robot_length, "robot"))
        img = self.cam.render(ents, NO_BOX)
        res = self.tracker.update(img, self.k * DT, robot_prior_cm=prior, labels_cm=labels)
        self.k += 1
        return res


def err(p, truth):
    return math.hypot(p.x_cm - truth[0], p.y_cm - truth[1])


def herr_deg(p, truth):
    return abs(math.degrees((p.heading_rad - truth[2] + math.pi) % (2 * math.pi) - math.pi))


def line(x0, y0, heading, speed, t):
    return (x0 + speed * t * math.cos(heading), y0 + speed * t * math.sin(heading), heading)


def run_scene(rig, fish_paths, robot_path, n, labels=True):
    """Run n frames; returns the per-frame max position error and the tracked/true pairs of the last frame."""
    worst = []
    for k in range(n):
        t = k * DT
        fish = [p(t) for p in fish_paths]
        robot = robot_path(t) if robot_path else None
        lab = None
        if labels and k == 0:
            lab = [(f[0], f[1]) for f in fish] + ([(robot[0], robot[1])] if robot else [])
        res = rig.step(fish, robot, labels=lab)
        errs = [err(p, f) for p, f in zip(res.fish, fish)]
        if robot:
            errs.append(err(res.robot, robot))
        worst.append(max(errs))
    return np.array(worst), res, fish, robot


def test_fish_fish_crossing_keeps_identities_and_heads():
    # two fish of the same size cross at 60 degrees; their bodies overlap at the crossing (t = 2 s)
    rig = Rig(fish_lengths=(3.0, 3.0), robot_length=None)
    a = lambda t: line(-20, 0, 0.0, 10, t)  # noqa: E731
    b = lambda t: line(-10, -17.32, math.radians(60), 10, t)  # noqa: E731
    worst, res, fish, _ = run_scene(rig, [a, b], None, 100)
    assert worst.max() < 1.0  # never swapped (a swap would be an error of several cm)
    assert err(res.fish[0], fish[0]) < 0.1 and err(res.fish[1], fish[1]) < 0.1
    assert herr_deg(res.fish[0], fish[0]) < 5 and herr_deg(res.fish[1], fish[1]) < 5


def test_head_on_pass_of_fish_and_replica_through_each_other():
    # the hardest crossing: head-on on the same line, the bodies fully overlap for a few frames
    rig = Rig()
    fish = lambda t: line(-10, 5, 0.0, 8, t)  # noqa: E731
    robot = lambda t: line(10, 5, math.pi, 8, t)  # noqa: E731
    worst, res, f, r = run_scene(rig, [fish], robot, 60)
    assert worst.max() < 1.0
    assert res.fish[0].x_cm > 0 > res.robot.x_cm  # they came out on the right sides
    assert herr_deg(res.fish[0], f[0]) < 5 and herr_deg(res.robot, r) < 5


def test_fish_swimming_alongside_the_replica_in_contact():
    # the fish closes in on the replica's flank, touches it (centre lines 0.7 cm apart) for 2 s, veers away
    rig = Rig()

    def fish(t):
        if t < 0.5:
            y = -4.0 + 6.6 * t
        elif t < 2.5:
            y = -0.7
        else:
            y = -0.7 - 6 * (t - 2.5)
        h = math.atan2(6.6, 6) if t < 0.5 else (0.0 if t < 2.5 else -math.atan2(6, 6))
        return (-20 + 6 * t, y, h)

    def robot(t):
        return (-19 + 6 * t, 0.0, 0.0)

    worst, res, f, r = run_scene(rig, [fish], robot, 100)
    in_contact = worst[15:60]
    assert np.median(in_contact) < 0.3 and worst.max() < 1.0
    assert err(res.fish[0], f[0]) < 0.1 and err(res.robot, r) < 0.1


def test_fish_fish_contact_at_rest_then_apart():
    # one fish noses into the other's side, both rest for 1.2 s, then leave in opposite directions
    rig = Rig(fish_lengths=(3.0, 3.0), robot_length=None)

    def a(t):  # heading +y, stops with its snout at the flank of b
        return (0.0, -10 + 7 * min(t, 1.2) - 7 * max(0.0, t - 2.4), math.pi / 2 if t < 2.4 else -math.pi / 2)

    def b(t):
        return (0.0 + 8 * max(0.0, t - 2.4), 0.0, 0.0)

    worst, res, f, _ = run_scene(rig, [a, b], None, 110)
    assert worst.max() < 1.2
    assert err(res.fish[0], f[0]) < 0.1 and err(res.fish[1], f[1]) < 0.1


def test_head_and_tail_follow_motion_with_hysteresis():
    rig = Rig(robot_length=None, heading_flip_frames=4)
    x = -10.0
    # swim +x for 1 s: heading 0
    for k in range(25):
        res = rig.step([(x + 0.3 * k, 0.0, 0.0)])
    assert herr_deg(res.fish[0], (0, 0, 0.0)) < 3
    x = -10 + 0.3 * 24
    # the body axis stays, the fish drifts backwards for 2 frames (a jolt): no flip
    for k in range(1, 3):
        res = rig.step([(x - 0.3 * k, 0.0, 0.0)])
    assert herr_deg(res.fish[0], (0, 0, 0.0)) < 3
    x -= 0.6
    for k in range(1, 11):  # forward again
        res = rig.step([(x + 0.3 * k, 0.0, 0.0)])
    assert herr_deg(res.fish[0], (0, 0, 0.0)) < 3
    x += 3.0
    # now it keeps moving backwards: after heading_flip_frames frames of contrary motion the tracker
    # believes the motion (a naive per-frame rule flips at once; a shape-only rule never)
    flipped_at = None
    for k in range(1, 16):
        res = rig.step([(x - 0.3 * k, 0.0, 0.0)])
        if flipped_at is None and abs(res.fish[0].heading_rad) > math.pi / 2:
            flipped_at = k
    assert flipped_at is not None and flipped_at >= 4


def test_a_turn_on_the_spot_is_followed_without_flips():
    rig = Rig(fish_lengths=(), robot_length=3.5)
    for k in range(60):  # the robot turns on the spot by 12 degrees a frame, two full turns
        h = math.radians(12 * k)
        res = rig.step([], (5.0, 5.0, h))
        assert herr_deg(res.robot, (0, 0, h)) < 5


def test_missed_frames_are_predicted_then_lost_then_found_again():
    rig = Rig(robot_length=None, max_missed_frames=5)
    path = lambda k: (-20 + 0.4 * k, 10.0, 0.0)  # noqa: E731
    for k in range(20):
        res = rig.step([path(k)])
    assert res.fish_quality == [Q_MEASURED]
    qualities, poses = [], []
    for k in range(20, 28):  # the fish vanishes (e.g. under a reflection) for 8 frames
        res = rig.step([path(k)], hide=(0,))
        qualities.append(res.fish_quality[0])
        poses.append(res.fish[0])
    assert qualities[:5] == [Q_PREDICTED] * 5 and qualities[5:] == [Q_LOST] * 3
    assert err(poses[2], path(22)) < 0.3  # the constant-velocity prediction
    assert poses[5] is None and res.quality == Q_LOST
    for k in range(28, 31):
        res = rig.step([path(k)])
    assert res.fish_quality == [Q_MEASURED] and err(res.fish[0], path(30)) < 0.1


def test_robot_prior_picks_the_replica_blob():
    # a big fish (4 cm) and a small replica (2.5 cm): by size alone the fish looks like the replica
    fish, robot = (-10.0, 0.0, 0.0), (10.0, 0.0, 0.0)
    rig = Rig(fish_lengths=(4.0,), robot_length=2.5)
    res = rig.step([fish], robot)
    assert err(res.robot, fish) < 0.2  # wrong without a prior
    rig = Rig(fish_lengths=(4.0,), robot_length=2.5)
    res = rig.step([fish], robot, prior=(9.0, 1.0))
    assert err(res.robot, robot) < 0.1 and err(res.fish[0], fish) < 0.1


def test_n_fish_and_the_robot_on_crossing_circles():
    rig = Rig(fish_lengths=(3.0, 2.6, 3.3), robot_length=3.5)

    def circ(r, w, ph, sign=1):
        return lambda t: (r * math.cos(w * t + ph), r * math.sin(w * t + ph), w * t + ph + sign * math.pi / 2)

    paths = [circ(15, 0.6, 0.0), circ(15, -0.6, 2.0, -1), circ(16, 0.5, 4.0)]
    worst, *_ = run_scene(rig, paths, circ(15.5, -0.5, 1.0, -1), 150)
    assert np.median(worst) < 0.2 and worst.max() < 1.0


def test_roi_mode_gives_the_same_poses_as_full_frame_search():
    paths = [lambda t: line(-20, 3, 0.2, 9, t)]
    robot = lambda t: line(20, -3, math.pi - 0.3, 7, t)  # noqa: E731
    out = {}
    for roi in (True, False):
        rig = Rig(roi_mode=roi)
        poses = []
        for k in range(40):
            res = rig.step([paths[0](k * DT)], robot(k * DT))
            poses.append((res.fish[0].x_cm, res.fish[0].y_cm, res.robot.x_cm, res.robot.y_cm))
        out[roi] = (np.array(poses), rig.tracker.full_frames)
    assert out[True][0] == pytest.approx(out[False][0], abs=1e-9)
    assert out[True][1] <= 2 and out[False][1] == 40


def test_empty_tank_and_bad_frames():
    rig = Rig(robot_length=None)
    res = rig.step([], hide=(0,))
    assert res.fish == [None] and res.quality == Q_LOST and res.n_blobs == 0
    with pytest.raises(FrameError, match="768x768"):
        rig.tracker.update(np.zeros((100, 120), np.uint8), 1.0)
    with pytest.raises(FrameError, match="uint8"):
        rig.tracker.update(np.zeros((768, 768), np.float32), 1.0)
    with pytest.raises(FrameError, match="2-D"):
        rig.tracker.update(np.zeros((768, 768, 3), np.uint8), 1.0)


@pytest.mark.parametrize("offset_cm", [0.0, 0.6])
def test_fish_darting_across_the_replica_while_it_turns_on_the_spot(offset_cm):
    # seen in a simulated trial: the replica turns on the spot (9 degrees a frame) while the fish speeds
    # up from 10 to 20 cm/s and swims right across it; identities must survive the overlap
    rig = Rig()

    def fish(t):
        v0, a = 10.0, 10.0  # cm/s, cm/s^2
        s = v0 * t + 0.5 * a * t * t
        return (-12 + s, offset_cm, 0.0)

    def robot(t):
        return (0.0, 0.0, math.radians(-40 + 225 * t))

    worst, res, f, r = run_scene(rig, [fish], robot, 45)
    assert f[0][0] > 8  # the fish is well past the replica
    assert worst.max() < 1.0
    assert err(res.fish[0], f[0]) < 0.1 and err(res.robot, r) < 0.1


@pytest.mark.parametrize("lateral_end_cm", [0.0, 0.5])
def test_replica_overtaking_the_fish_over_its_body(lateral_end_cm):
    # seen in a simulated trial: side by side, same heading; the replica speeds up and drives over the
    # fish (their bodies overlap for about a second) and on ahead of it
    rig = Rig()
    h = math.radians(-56)
    c, s = math.cos(h), math.sin(h)

    def fish(t):
        a = 8 * t
        return (-10 + a * c, 10 + a * s, h)

    def robot(t):
        a = -1.0 + 8 * t + 0.5 * 12 * t * t  # cm along the heading, accelerating at 12 cm/s^2
        lat = 1.8 + (lateral_end_cm - 1.8) * min(1.0, t / 0.8)  # closing in from the side
        return (-10 + a * c - lat * s, 10 + a * s + lat * c, h)

    worst, res, f, r = run_scene(rig, [fish], robot, 60)
    along = (r[0] - f[0][0]) * c + (r[1] - f[0][1]) * s
    assert along > 5  # the replica is well ahead now
    assert worst.max() < 1.0
    assert err(res.fish[0], f[0]) < 0.1 and err(res.robot, r) < 0.1
