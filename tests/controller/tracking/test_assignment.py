"""Blobs to targets (controller.tracking.assignment) and the mass check after a contact
(controller.tracking.contacts), by hand on a few targets and blobs, without images."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.config import TanksideConfig
from controller.tracking.assignment import (
    BIG,
    best_assignment,
    blob_capacities,
    gated_costs,
    seat_costs,
    seat_new_targets,
)
from controller.tracking.calibration import Calibration
from controller.tracking.contacts import ContactResolver
from controller.tracking.detection import Blob
from controller.tracking.targets import FISH, ROBOT, Target


def blob(area_px: int = 100, mass: float = 0.0) -> Blob:
    return Blob(0.0, 0.0, area_px, 0.0, 3.0, 1.0, 0.0, 0, 0, np.zeros((1, 1), np.uint8), mass=mass)


def fish(index: int, *, active: bool = True, seen: bool = True, x: float = 0.0, y: float = 0.0,
         missed: int = 0, area_px: float = 0.0, mass: float = 0.0, t_last_s: float = 0.0) -> Target:
    return Target(FISH, index, 3.0, x=x, y=y, active=active, seen=seen, missed=missed, area_px=area_px,
                  mass=mass, t_last_s=t_last_s)


def test_gates_active_missed_lost_labelled_and_new_targets():
    blobs_cm = [(0.0, 0.0), (10.0, 0.0)]
    targets = [
        fish(0),  # active at its prediction (1, 0): gate 6 cm
        fish(1, missed=1),  # missed once: gate 12 cm around (1, 0)
        fish(2, active=False, x=10.0, y=5.0, t_last_s=9.9),  # lost 0.1 s ago: gate 6 + 3 = 9 cm
        Target(ROBOT, 0, 3.5),  # never seen, no label -> a new target
    ]
    preds = [(1.0, 0.0), (1.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
    cost, any_new = gated_costs(targets, preds, blobs_cm, 10.0, 6.0, None, None)
    assert any_new
    assert cost[0, 0] == pytest.approx(1.0) and cost[0, 1] == BIG  # 9 cm > 6 cm
    assert cost[1, 0] == pytest.approx(1.0) and cost[1, 1] == pytest.approx(9.0)  # 9 cm <= 12 cm
    # lost: around its last position (10, 5), not its prediction: 5 cm to blob 1, sqrt(125) = 11.2 to blob 0
    assert cost[2, 1] == pytest.approx(5.0) and cost[2, 0] == BIG
    assert (cost[3] == BIG).all()
    # the robot's prior labels the unseen robot: gate 6 cm around it, no new target left
    cost, any_new = gated_costs(targets, preds, blobs_cm, 10.0, 6.0, (7.0, 4.0), None)
    assert not any_new and cost[3, 1] == pytest.approx(5.0) and cost[3, 0] == BIG


def test_capacities_from_the_median_fish_area():
    targets = [fish(0, area_px=100.0), fish(1, area_px=120.0), fish(2, area_px=0.0), Target(ROBOT, 0, 3.5)]
    # median of the learnt fish areas (100, 120) = 120 (upper median): 250/120 = 2.08 -> 2; 50/120 -> at
    # least 1; 700/120 = 5.8 -> at most the 4 targets
    assert blob_capacities(targets, [blob(250), blob(50), blob(700)]) == [2, 1, 4]
    # nothing learnt yet: one body per blob
    assert blob_capacities([fish(0), fish(1)], [blob(250), blob(50)]) == [1, 1]


def test_seats_and_the_hungarian_method_share_a_merged_blob():
    # two targets, both 1 cm from blob 0 (two seats) and far from blob 1
    cost = np.array([[1.0, BIG], [1.0, BIG]])
    seat_cost, seats = seat_costs(cost, [2, 1], 0.5)
    assert seats == [0, 0, 1]
    assert seat_cost.tolist() == [[1.0, 1.5, BIG], [1.0, 1.5, BIG]]
    blobs = [blob(250), blob(100)]
    out, used, owners = best_assignment(seat_cost, seats, blobs)
    assert used == {0} and list(out.values()) == [blobs[0]]
    (holder,) = out
    assert owners == {0: [1 - holder]}
    # one seat per blob: the matrix is left as it is
    same, seats = seat_costs(cost, [1, 1], 0.5)
    assert same is cost and seats == [0, 1]


def test_new_targets_take_the_heaviest_free_blobs_robot_first():
    targets = [fish(0, active=False, seen=False), Target(ROBOT, 0, 3.5), fish(1)]
    blobs = [blob(mass=5.0), blob(mass=9.0), blob(mass=7.0)]
    out = {2: blobs[0]}
    seat_new_targets(targets, blobs, {0}, out)
    assert out == {2: blobs[0], 1: blobs[1], 0: blobs[2]}


def test_mass_check_swaps_only_clearly_different_bodies():
    cal = Calibration([(0, 0), (100, 0), (100, 100), (0, 100)])
    cfg = TanksideConfig().tracking
    contacts = ContactResolver(cfg, cal, 0.04)
    assert contacts.recent_frames == 25
    guppy, replica = fish(0, mass=100.0), Target(ROBOT, 0, 3.5, mass=300.0)
    # blobs given the wrong way round: keep = |ln 3| + |ln 1/3| = 2.197 > swap 0 + ln 1.2
    assert contacts.masses_say_swap(guppy, replica, blob(mass=300.0), blob(mass=100.0))
    assert not contacts.masses_say_swap(guppy, replica, blob(mass=100.0), blob(mass=300.0))
    # two guppies whose masses differ by less than 25 %: never by mass
    assert not contacts.masses_say_swap(fish(0, mass=100.0), fish(1, mass=120.0), blob(mass=120.0),
                                        blob(mass=100.0))
    # better the other way round, but by less than the factor 1.2: 150 / 100 learnt, blobs 120 / 130 ->
    # keep |ln 0.8| + |ln 1.3| = 0.486, swap |ln 0.867| + |ln 1.2| = 0.325; 0.325 + ln 1.2 = 0.508 > 0.486
    keep = abs(math.log(120 / 150)) + abs(math.log(130 / 100))
    swap = abs(math.log(130 / 150)) + abs(math.log(120 / 100))
    assert swap < keep < swap + math.log(1.2)
    assert not contacts.masses_say_swap(fish(0, mass=150.0), fish(1, mass=100.0), blob(mass=120.0),
                                        blob(mass=130.0))
