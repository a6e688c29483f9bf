"""End to end: the simulated tank rendered by the camera and tracked (TrackedWorld), with forced
contacts between the fish and the replica; the accuracy bounds of docs/tracking.md."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.config import load_config
from controller.sim.world import SimulatedWorld
from controller.tracking.world import TrackedWorld
from tests.support.tracking_scenes import scene_config


def chase(tw: TrackedWorld, steps: int, cap_cm_s: float = 14.0) -> tuple[int, list]:
    """The robot is sent onto the (tracked) fish every step, so they keep touching. Returns the number of
    frames in contact (true centres closer than the replica's length) and the observations."""
    contacts = 0
    obs_all = []
    for _ in range(steps):
        obs = tw.observe()
        obs_all.append(obs)
        f, r = obs.truth_fish[0], obs.truth_robot
        if math.hypot(f.x_cm - r.x_cm, f.y_cm - r.y_cm) < 3.5:
            contacts += 1
        target = (obs.fish[0].x_cm, obs.fish[0].y_cm) if obs.fish[0] is not None else None
        tw.command(target, cap_cm_s)
        tw.advance()
    return contacts, obs_all


def test_rendered_trial_with_contacts_meets_the_accuracy_bounds():
    # the robot may go right to the walls, where the fish likes to be, so that it can touch the fish
    cfg = scene_config({"robot": {"target_margin_cm": 0.0}})
    inner = SimulatedWorld(cfg, np.random.default_rng(11), n_fish=1, with_robot=True, fish_in_box=False)
    tw = TrackedWorld(inner, cfg, resolution=1024, seed=3)
    contacts, obs = chase(tw, 75 * 25)  # 75 s
    acc = tw.accuracy()
    assert contacts >= 25, f"the scene must include contacts, got {contacts} frames"
    assert acc["frames"] == 75 * 25
    assert acc["position_error_median_cm"] < 0.2
    assert acc["position_error_p99_cm"] < 1.0
    assert acc["heading_error_median_deg"] < 10.0
    assert acc["identity_switches"] == 0
    assert set(acc) >= {"position_error_median_cm", "position_error_p99_cm", "heading_error_median_deg",
                        "identity_switches", "frames_lost"}
    # the observation carries tracked poses (not the truth) and the truth alongside
    assert any(o.fish[0].x_cm != o.truth_fish[0].x_cm for o in obs[:50])
    assert all(0.0 <= o.quality <= 1.0 for o in obs)


def test_two_fish_and_the_robot_through_the_camera():
    cfg = scene_config({"robot": {"target_margin_cm": 0.0}})
    inner = SimulatedWorld(cfg, np.random.default_rng(5), n_fish=2, with_robot=True, fish_in_box=False)
    tw = TrackedWorld(inner, cfg, resolution=768, seed=1)
    chase(tw, 30 * 25)
    acc = tw.accuracy()
    assert acc["position_error_median_cm"] < 0.2 and acc["position_error_p99_cm"] < 1.0
    assert acc["identity_switches"] == 0


def test_a_simulated_trial_through_the_camera_with_the_start_box():
    from controller.loop import run_unpaced, simulated_trial

    cfg = load_config(overrides={"protocol": {"trial_duration_s": 20.0}})
    run = simulated_trial(cfg, "competent", 4, None, camera=True, resolution=512)
    run_unpaced(run)
    acc = run.world.accuracy()
    assert acc["frames"] == run.step_index
    assert acc["position_error_median_cm"] < 0.2 and acc["identity_switches"] == 0


def test_accuracy_counts_switches_and_lost_frames():
    from controller.tracking.world import AccuracyReport
    from controller.world import Pose

    rep = AccuracyReport(1, True, identity_margin_cm=0.5, identity_min_frames=2)
    a, b = Pose(0, 0, 0), Pose(10, 0, math.pi)
    rep.add([a, b], [a, b], [1.0, 1.0])
    rep.add([b, a], [a, b], [1.0, 1.0])  # one frame on the other's truth: not yet a switch
    rep.add([a, b], [a, b], [1.0, 1.0])
    rep.add([b, a], [a, b], [1.0, 1.0])  # swapped for two frames: both tracks switched
    rep.add([b, a], [a, b], [1.0, 1.0])
    rep.add([b, a], [a, b], [1.0, 1.0])  # still swapped: no new switch
    rep.add([None, b], [a, b], [0.0, 1.0])
    s = rep.summary()
    assert s["identity_switches"] == 2 and s["frames_swapped"] == 8
    assert s["frames_lost"] == 1 and s["frames"] == 7
    # errors 0,0 | 10,10 | 0,0 | 10,10 x3 | 0 -> 13 values, 8 of them 10: median 10
    assert s["position_error_median_cm"] == pytest.approx(10.0)
