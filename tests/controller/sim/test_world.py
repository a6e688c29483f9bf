"""SimulatedWorld (controller.world.World): determinism, the start, the door, the lid and the box."""

from __future__ import annotations

import math

import numpy as np

from controller.config import TanksideConfig
from controller.geometry import Tank, milling_centre
from controller.sim.population import draw_traits
from controller.sim.world import SimulatedWorld

CFG = TanksideConfig()
DT = CFG.dt_s
TANK = Tank.from_config(CFG.tank)


def run(seed: int, steps: int = 1500, n_fish: int = 2):
    w = SimulatedWorld(CFG, np.random.default_rng(seed), n_fish=n_fish, with_robot=True, fish_in_box=True)
    w.set_door_open(True)
    cx, cy = milling_centre(TANK, CFG.protocol)
    poses = []
    for k in range(steps):
        a = 0.8 * k * DT
        w.command((cx + 10 * math.cos(a), cy + 10 * math.sin(a)), 8.0)
        w.advance()
        o = w.observe()
        poses.append([(p.x_cm, p.y_cm, p.heading_rad) for p in o.fish] + [(o.robot.x_cm, o.robot.y_cm, o.robot.heading_rad)])
    return poses


def test_same_seed_same_poses_other_seed_other_poses():
    assert run(7) == run(7)
    assert run(7) != run(8)


def test_observation_is_the_truth():
    w = SimulatedWorld(CFG, np.random.default_rng(0), n_fish=3, with_robot=True, fish_in_box=False)
    w.advance()
    o = w.observe()
    assert len(o.fish) == 3 and o.truth_fish == o.fish and o.truth_robot == o.robot
    assert o.quality == 1.0 and o.fish_quality == [1.0, 1.0, 1.0]
    assert o.t_s == w.t_s == DT
    assert len(w.fish_body_lengths_cm) == 3 and all(1.5 <= b <= 5 for b in w.fish_body_lengths_cm)
    assert not w.box_present  # no box when the fish start free


def test_without_robot():
    w = SimulatedWorld(CFG, np.random.default_rng(0), n_fish=2, with_robot=False, fish_in_box=False)
    w.command((10.0, 10.0), 20.0)  # ignored
    w.advance()
    o = w.observe()
    assert o.robot is None and o.truth_robot is None and not w.has_robot


def test_robot_starts_on_the_milling_circle():
    w = SimulatedWorld(CFG, np.random.default_rng(0))
    cx, cy = milling_centre(TANK, CFG.protocol)
    r = w.observe().robot
    assert math.hypot(r.x_cm - cx, r.y_cm - cy) == __import__("pytest").approx(CFG.protocol.milling_diameter_cm / 2)
    assert w.box_present and w.lid_present and not w.door_open
    assert all(TANK.in_box(p.x_cm, p.y_cm) for p in w.observe().fish)


def emergence_time_s(seed: int, lid_removed: bool = False, limit_s: float = 600.0, cfg=CFG) -> float:
    """Seconds from opening the door until the fish's whole body is out of the box (docs/method.md §2)."""
    traits = [draw_traits(cfg.guppy, np.random.default_rng(seed + 500))]
    w = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=True, traits=traits)
    if lid_removed:
        w.remove_lid()
    w.set_door_open(True)
    f = w.fish[0]
    for k in range(int(limit_s / DT)):
        w.advance()
        if TANK.box_depth(f.x_cm, f.y_cm) < -0.5 * f.body_length_cm:
            return (k + 1) * DT
    return math.inf


def test_fish_leaves_only_through_the_open_door():
    left = 0
    for seed in range(12):
        w = SimulatedWorld(CFG, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=True)
        w.set_door_open(True)
        f = w.fish[0]
        for _ in range(int(300 / DT)):
            x0, y0, inside0 = f.x_cm, f.y_cm, f.in_box
            w.advance()
            if inside0 and not f.in_box:
                # it crossed the hypotenuse between the door posts (door 3 cm wide around its centre)
                u0, v0 = (x0 - TANK.box_corner[0]) * TANK.sx, (y0 - TANK.box_corner[1]) * TANK.sy
                u1, v1 = (f.x_cm - TANK.box_corner[0]) * TANK.sx, (f.y_cm - TANK.box_corner[1]) * TANK.sy
                d0, d1 = TANK.box_leg_cm - u0 - v0, TANK.box_leg_cm - u1 - v1
                k = d0 / (d0 - d1)
                along = abs((u0 - v0) + k * ((u1 - u0) - (v1 - v0))) / math.sqrt(2.0)
                assert along < TANK.door_width_cm / 2
                left += 1
                break
    assert left >= 8  # most fish come out within 5 minutes of the door opening


def test_lid_removal_raises_the_urge_to_leave():
    w = SimulatedWorld(CFG, np.random.default_rng(2), n_fish=1, with_robot=True, fish_in_box=True)
    f = w.fish[0]
    r = w.robot
    assert f.exit_hazard_per_s(True, r.x_cm, r.y_cm) == 0.0  # door closed
    w.set_door_open(True)
    with_lid = f.exit_hazard_per_s(True, r.x_cm, r.y_cm)
    w.remove_lid()
    assert f.exit_hazard_per_s(True, r.x_cm, r.y_cm) == __import__("pytest").approx(with_lid * CFG.guppy.lid_urge_factor)
    # the milling replica near the door draws the fish out: without the robot the hazard is lower
    assert f.exit_hazard_per_s(False, 0.0, 0.0) < f.exit_hazard_per_s(True, r.x_cm, r.y_cm)
    # end to end, with a clearly stronger urge (x4) the same fish leave sooner on average
    strong = CFG.model_copy(update={"guppy": CFG.guppy.model_copy(update={"lid_urge_factor": 4.0})})
    seeds = range(12)
    slow = np.mean([min(600.0, emergence_time_s(s, cfg=strong)) for s in seeds])
    quick = np.mean([min(600.0, emergence_time_s(s, lid_removed=True, cfg=strong)) for s in seeds])
    assert quick < slow


def test_removing_the_box_frees_the_fish():
    freed = 0
    for seed in range(10):
        w = SimulatedWorld(CFG, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=True)
        for _ in range(int(20 / DT)):
            w.advance()
        w.remove_box()  # door never opened
        assert not w.box_present and not w.fish[0].in_box
        for _ in range(int(60 / DT)):
            w.advance()
            if TANK.box_depth(w.fish[0].x_cm, w.fish[0].y_cm) < -3.0:
                freed += 1
                break
    assert freed >= 8
