"""The simulated robot (docs/method.md §7): kinematics, rotate-then-drive, ramps, speed cap, walls, PID."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.config import TanksideConfig
from controller.geometry import Tank
from controller.robot.link import RobotLink
from controller.robot.pid import PID
from controller.robot.simulated import SimulatedRobot, body_velocity, wheel_speeds, wheel_top_speed_cm_s

# The hand-worked ramp figures below (steps to the cap, metres lost to the ramp) are for ramps of 40 and
# 80 cm/s^2, given explicitly here; the defaults (calibrated on the real robot, docs/robot.md) are softer,
# and test_default_ramps_are_the_calibrated_ones checks the controller with them.
CFG = TanksideConfig(robot={**TanksideConfig().robot.model_dump(), "accel_cm_s2": 40.0, "decel_cm_s2": 80.0})
TANK = Tank.from_config(CFG.tank)
DT = CFG.dt_s


def make(x=0.0, y=0.0, h=0.0, cfg=CFG):
    return SimulatedRobot(cfg, TANK, x, y, h)


def test_body_velocity_hand_worked():
    # v = (10 + 20) / 2 = 15 cm/s; omega = (20 - 10) / 8.4 = 1.190476 rad/s (counter-clockwise)
    v, w = body_velocity(10.0, 20.0, 8.4)
    assert v == pytest.approx(15.0)
    assert w == pytest.approx(1.1904762, rel=1e-6)
    # spinning on the spot: -5, +5 -> v = 0, omega = 10 / 8.4
    v, w = body_velocity(-5.0, 5.0, 8.4)
    assert v == 0.0 and w == pytest.approx(1.1904762, rel=1e-6)


def test_wheel_speeds_inverse_and_saturation():
    # v = 15, omega = 10 / 8.4 -> half turn = 5 -> (10, 20)
    vl, vr = wheel_speeds(15.0, 10.0 / 8.4, 8.4, 54.96)
    assert (vl, vr) == (pytest.approx(10.0), pytest.approx(20.0))
    # top wheel speed: 164 rpm / 60 * pi * 6.4 cm = 54.956 cm/s
    top = wheel_top_speed_cm_s(CFG.robot)
    assert top == pytest.approx(164 / 60 * math.pi * 6.4)
    assert top == pytest.approx(54.956, abs=1e-3)
    # forward 60 cm/s is above the top wheel speed: both wheels saturate at 54.956
    assert wheel_speeds(60.0, 0.0, 8.4, top) == (pytest.approx(top), pytest.approx(top))
    # turn has priority: omega = 4 rad/s -> half turn 16.8; forward limited to 54.956 - 16.8 = 38.156
    vl, vr = wheel_speeds(50.0, 4.0, 8.4, top)
    assert vr == pytest.approx(top) and vl == pytest.approx(top - 2 * 16.8)


def test_pid_hand_worked():
    # kp 2, ki 1, kd 0.5, dt 0.1.  e=1: I=0.1, D=0 (first step) -> 2 + 0.1 = 2.1
    # e=1: I=0.2, D=0 -> 2.2;  e=0: I=0.2, D=(0-1)/0.1=-10 -> 0 + 0.2 - 5 = -4.8
    pid = PID(2.0, 1.0, 0.5, 0.1)
    assert pid.update(1.0) == pytest.approx(2.1)
    assert pid.update(1.0) == pytest.approx(2.2)
    assert pid.update(0.0) == pytest.approx(-4.8)
    # anti wind-up: the integral stays within its limit
    pid = PID(0.0, 1.0, 0.0, 0.1, i_limit=0.3)
    for _ in range(10):
        out = pid.update(1.0)
    assert out == pytest.approx(0.3)


def test_the_link_caps_the_speed_and_close_stops_the_robot():
    # the RobotLink contract (controller/robot/link.py), through the protocol's two calls only
    r = make(-30.0, 0.0, 0.0)
    link: RobotLink = r
    link.send((30.0, 0.0), 1000.0)
    assert 0 < r.speed_cap_cm_s <= CFG.robot.speed_cap_cm_s
    link.send((30.0, 0.0), float("nan"))
    assert r.speed_cap_cm_s == 0.0
    link.send((30.0, 0.0), 10.0)
    for _ in range(50):
        r.step()
    assert r.speed_cm_s > 5.0
    link.close()
    for _ in range(100):
        r.step()
    x_cm = r.x_cm
    r.step()
    assert r.target_cm is None
    assert r.speed_cm_s == pytest.approx(0.0, abs=1e-9) and r.x_cm == pytest.approx(x_cm, abs=1e-9)


def test_straight_drive_integrates_pose():
    # heading exactly at the target: no turn; after the ramp the robot moves along +x only
    r = make(-30.0, 0.0, 0.0)
    r.send((30.0, 0.0), 10.0)
    for _ in range(50):
        r.step()
    assert r.y_cm == pytest.approx(0.0, abs=1e-9)
    assert r.heading_rad == pytest.approx(0.0, abs=1e-9)
    assert r.speed_cm_s == pytest.approx(10.0, abs=0.05)
    # 2 s at <= 10 cm/s from x = -30: at most 20 cm travelled; the ramp (40 cm/s^2) costs ~1.25 cm
    assert -30.0 + 17.0 < r.x_cm <= -30.0 + 20.0


def test_rotates_before_driving():
    r = make(0.0, 0.0, 0.0)
    r.send((-20.0, 0.0), 20.0)  # target straight behind
    turned_first = facing = False
    for _ in range(100):
        r.step()
        err = abs((math.pi - r.heading_rad + math.pi) % (2 * math.pi) - math.pi)
        if not facing and err > CFG.robot.rotate_first_rad + 0.2:
            # still facing away: essentially on the spot
            assert abs(r.speed_cm_s) < 1.0
            assert math.hypot(r.x_cm, r.y_cm) < 0.3
            turned_first = True
        facing = facing or err < CFG.robot.rotate_first_rad
    assert turned_first and facing
    assert r.x_cm < -15.0  # and then it drove there


def test_speed_reference_is_a_linear_ramp():
    r = make(-40.0, 0.0, 0.0)
    r.send((40.0, 0.0), 30.0)
    refs, speeds = [], []
    for _ in range(40):
        r.step()
        refs.append(r.speed_ref_cm_s)
        speeds.append(r.speed_cm_s)
    step = CFG.robot.accel_cm_s2 * DT  # 40 * 0.04 = 1.6 cm/s per step
    for k, ref in enumerate(refs):
        assert ref == pytest.approx(min(30.0, (k + 1) * step))
    # the body follows the ramp with the motor lag, never overshooting the cap; it takes >= 30 / 40 s
    assert max(speeds) <= 30.0 + 1e-9
    first_at_cap = next(i for i, v in enumerate(speeds) if v > 29.0)
    assert (first_at_cap + 1) * DT >= 30.0 / CFG.robot.accel_cm_s2


def test_stops_on_a_linear_ramp_at_the_target():
    # a constant deceleration a stops from speed v within v^2 / (2 a): the reference never exceeds
    # sqrt(2 a (dist - arrive)) (dist measured before the step), falls by at most a * dt per step,
    # and the robot does not overshoot
    r = make(-20.0, 0.0, 0.0)
    r.send((0.0, 0.0), 20.0)
    a = CFG.robot.decel_cm_s2
    prev_ref = 0.0
    for _ in range(150):
        dist = math.hypot(r.x_cm, r.y_cm)
        r.step()
        assert r.speed_ref_cm_s <= math.sqrt(2 * a * max(0.0, dist - CFG.robot.arrive_cm)) + 1e-9
        assert r.speed_ref_cm_s >= prev_ref - a * DT - 1e-9
        prev_ref = r.speed_ref_cm_s
        assert r.x_cm <= 0.0
    assert math.hypot(r.x_cm, r.y_cm) < CFG.robot.arrive_cm + 0.1
    assert abs(r.speed_cm_s) < 0.05


def test_speed_cap_each_step():
    r = make(-40.0, -40.0, math.pi / 4)
    r.send((40.0, 40.0), 30.0)
    for _ in range(40):
        r.step()
    assert r.speed_cm_s == pytest.approx(30.0, abs=0.1)
    r.send((40.0, 40.0), 5.0)  # lower cap: holds from this step on
    r.step()
    assert r.speed_cm_s <= 5.0 + 1e-9
    r.send((40.0, 40.0), 500.0)  # above the robot's own cap of 35
    for _ in range(30):
        r.step()
        assert r.speed_cm_s <= CFG.robot.speed_cap_cm_s + 1e-9
    assert r.speed_cap_cm_s == CFG.robot.speed_cap_cm_s


def test_none_target_holds_still():
    r = make()
    r.send((30.0, 0.0), 20.0)
    for _ in range(30):
        r.step()
    r.send(None, 20.0)
    for _ in range(30):
        r.step()
    x = r.x_cm
    r.step()
    assert r.speed_cm_s == pytest.approx(0.0, abs=1e-6) and r.x_cm == pytest.approx(x, abs=1e-6)


@pytest.mark.parametrize("start,target", [((0, 0, math.pi / 2), (20, -15)), ((30, 30, 0.0), (-25, 10)),
                                          ((-40, 10, -3.0), (-40, -30))])
def test_reaches_a_target(start, target):
    r = make(*start)
    r.send(target, 16.8)
    for _ in range(int(8 / DT)):  # up to 2 s to turn round (docs/robot.md), then at most 58 cm at 16.8 cm/s
        r.step()
    assert math.hypot(r.x_cm - target[0], r.y_cm - target[1]) < CFG.robot.arrive_cm + 0.1


def test_targets_are_clamped_inside_the_walls():
    r = make()
    r.send((80.0, -70.0), 30.0)
    m = CFG.robot.target_margin_cm
    assert r.target_cm == (50.0 - m, -(50.0 - m))


@settings(max_examples=40, deadline=None)
@given(
    x=st.floats(-60, 60), y=st.floats(-60, 60), h=st.floats(-4, 4),
    targets=st.lists(st.tuples(st.floats(-200, 200), st.floats(-200, 200), st.floats(-5, 60)), min_size=1, max_size=6),
)
def test_never_leaves_the_tank(x, y, h, targets):
    r = make(x, y, h)
    lim = 50.0 - CFG.robot.body_radius_cm
    for tx, ty, cap in targets:
        r.send((tx, ty), cap)
        for _ in range(40):
            r.step()
            assert abs(r.x_cm) <= lim + 1e-9 and abs(r.y_cm) <= lim + 1e-9
            assert r.speed_cm_s <= CFG.robot.speed_cap_cm_s + 1e-9


def test_default_ramps_are_the_calibrated_ones():
    # the defaults: 15 cm/s^2 up, 25 cm/s^2 down (benchmarks/calibrate_robot.py); 0 -> 10 cm/s takes
    # 10 / 15 = 0.67 s (17 steps) on the reference ramp, the stop from 10 cm/s 0.4 s (10 steps)
    cfg = TanksideConfig()
    assert (cfg.robot.accel_cm_s2, cfg.robot.decel_cm_s2) == (15.0, 25.0)
    r = make(-40.0, 0.0, 0.0, cfg=cfg)
    r.send((40.0, 0.0), 10.0)
    refs = []
    for _ in range(30):
        r.step()
        refs.append(r.speed_ref_cm_s)
    assert refs[0] == pytest.approx(15.0 * DT) and refs[15] == pytest.approx(16 * 15.0 * DT)
    assert refs[16] == pytest.approx(10.0) and refs[-1] == pytest.approx(10.0)
    r.send(None, 10.0)
    down = []
    for _ in range(12):
        r.step()
        down.append(r.speed_ref_cm_s)
    assert down[0] == pytest.approx(10.0 - 25.0 * DT) and down[9] == pytest.approx(0.0, abs=1e-9)


def test_turn_rate_hand_worked():
    import numpy as np

    from benchmarks.calibrate_robot import turn_rate_deg_s

    # 10 deg per step at 25 Hz, over 0.2 s windows (5 steps): 50 deg in 0.2 s = 250 deg/s
    assert turn_rate_deg_s(np.radians(np.arange(0.0, 100.0, 10.0)), 25.0) == pytest.approx([250.0] * 5)
    # wrapped: 170 deg to -170 deg is a 20 deg turn, in one step at 5 Hz: 100 deg/s
    assert turn_rate_deg_s(np.radians([170.0, -170.0]), 5.0) == pytest.approx([100.0])
    # a missing heading drops the windows it is in
    assert turn_rate_deg_s(np.array([0.0, np.nan, 0.1, 0.2]), 5.0) == pytest.approx([np.degrees(0.1) * 5.0])


def _turn_distance_deg_s(heading_kp: float, max_turn_rate_rad_s: float) -> float:
    """Mean |difference| of the 75th..99th percentiles of the simulated robot's turn rate (2 fixed and 2
    competent compiled trials) from the real robot trial's (tests/support/data reference), deg/s."""
    import numpy as np

    from benchmarks.calibrate_robot import _trial, quantile_distance
    from controller.config import config_to_dict
    from tests.support.reference_data import robot_trial_reference

    ref = robot_trial_reference()["robot_turn_rate_quantiles_deg_s"]
    d = config_to_dict(TanksideConfig())
    d["robot"].update(heading_kp=heading_kp, max_turn_rate_rad_s=max_turn_rate_rad_s)
    sim = np.concatenate([_trial((d, mode, 700_000 + i, "turn")) for mode in ("fixed", "competent") for i in (0, 1)])
    return quantile_distance(sim, ref["quantiles"], ref["values"])


def test_default_heading_controller_turns_like_the_real_robot():
    """docs/robot.md: heading_kp 1 and max_turn_rate_rad_s 3 (benchmarks/calibrate_robot.py --turning) give
    the upper quarter of the real robot's turn rates within about 10 deg/s; the former chosen 6 and 6 (a
    robot that spun on the spot at up to 340 deg/s) were about 90 deg/s off."""
    cfg = TanksideConfig()
    assert (cfg.robot.heading_kp, cfg.robot.max_turn_rate_rad_s) == (1.0, 3.0)
    assert _turn_distance_deg_s(1.0, 3.0) < 15.0
    assert _turn_distance_deg_s(6.0, 6.0) > 40.0
