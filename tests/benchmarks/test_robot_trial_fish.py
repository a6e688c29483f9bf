"""benchmarks/robot_trial_fish.py: the lead-loss rule by hand, the figures of a scripted track, and (where
the real robot trial is there) the figures docs/guppy-model.md quotes from it."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.robot_trial_fish import describe, lead_losses, real_trial_tracks, real_tracks, spinning_share
from controller.config import load_config
from tests.support.reference_data import real_data

CFG = load_config(None)


def test_lead_losses_by_hand():
    # dt 0.5 s: 30 cm for 3 steps (1.5 s > 1 s: a loss), back to 10, then 30 cm for 2 steps (1.0 s: not more
    # than 1 s, no loss); exactly 28 cm is not farther than 28
    d = np.array([30, 30, 30, 10, 30, 30, 10, 28, 28, 28, 28], float)
    assert lead_losses(d, 0.5) == [(0, 3)]
    assert lead_losses(d, 0.5, after_s=0.9) == [(0, 3), (4, 6)]
    assert lead_losses(d, 0.5, far_cm=27.0) == [(0, 3), (7, 11)]  # 28 cm for 2 s; (4, 6) still 1.0 s


def test_a_fish_resting_far_from_the_robot_is_not_following():
    # 60 s at 20 Hz: the robot drives a circle of 20 cm radius at 10 cm/s, the fish rests 45 cm from the centre
    dt = 0.05
    t = np.arange(1200) * dt
    robot = np.stack([20 * np.cos(t / 2), 20 * np.sin(t / 2)], axis=1)
    fish = np.tile([45.0, 0.0], (len(t), 1))
    f = describe(fish, robot, dt, CFG)
    assert f["idle_speed_p50"] == 0.0
    assert f["following_share"] < 0.05  # only while the score decays from its initial 0.5 below 0.4
    assert f["minutes"] == pytest.approx(1.0)
    # the fish is 25 to 65 cm from the robot, nearer than 28 cm only around the closest point of each pass
    # (t = 0, 12.6, 25.1, 37.7, 50.3 s): lost after each of the 5, i.e. 50 per 10 min
    assert f["losses_per_10_min"] == pytest.approx(50.0)
    assert f["idle_distance_p50"] > 45.0


@pytest.mark.skipif(not real_data("robot-trials"), reason="the real robot trial is not next to the checkout")
def test_the_real_trial_figures_quoted_in_the_docs():
    folder = real_data("robot-trials")[0].parent
    (name, fish, robot, dt), = real_tracks(folder)
    f = describe(fish, robot, dt, CFG)
    assert f["losses_per_10_min"] == pytest.approx(17.0, abs=0.05)
    assert f["following_distance_p50"] == pytest.approx(20.3, abs=0.05)
    assert f["idle_speed_p50"] == pytest.approx(0.0, abs=0.05)
    assert f["idle_distance_p50"] == pytest.approx(41.6, abs=0.05)


def test_a_robot_turning_on_the_spot_is_seen_spinning_and_one_driving_a_curve_is_not():
    # 20 s at 25 Hz: 10 s turning on the spot at 90 deg/s, then 10 s driving a circle at 10 cm/s (0.5 rad/s)
    dt = 0.04
    n = 250
    spin_h = np.arange(n) * dt * np.pi / 2
    t = np.arange(n) * dt
    drive_xy = np.stack([20 * np.sin(t / 2), 20 - 20 * np.cos(t / 2)], axis=1)
    xy = np.vstack([np.zeros((n, 2)), drive_xy])
    heading = np.r_[spin_h, spin_h[-1] + t / 2]
    share = spinning_share(xy, heading, dt)
    assert share == pytest.approx(0.5, abs=0.02)
    assert spinning_share(drive_xy, t / 2, dt) == 0.0
    fish = xy + [5.0, 0.0]
    f = describe(fish, xy, dt, CFG, heading)
    assert f["robot_spinning"] == pytest.approx(share)
    assert np.isnan(describe(fish, xy, dt, CFG)["robot_spinning"])


@pytest.mark.skipif(not real_data("robot-trials"), reason="the real robot trial is not next to the checkout")
def test_the_real_robot_moves_on_while_its_fish_follows():
    # docs/guppy-model-fits.md ("The robot side and the measurement"): 10.0 / 13.4 cm/s while the fish follows,
    # on the spot in 2.6 % of the frames (the simulated robot about a third of them)
    folder = real_data("robot-trials")[0].parent
    (_, tr), = real_trial_tracks(folder)
    f = describe(tr.fish[0].positions, tr.robot.positions, tr.dt_s, CFG, tr.robot.headings_rad)
    assert f["robot_following_speed_p50"] == pytest.approx(10.0, abs=0.05)
    assert f["robot_following_speed_p75"] == pytest.approx(13.4, abs=0.05)
    assert f["robot_spinning"] == pytest.approx(0.026, abs=0.0005)
