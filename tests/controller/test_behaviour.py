"""docs/method.md §2, 5, 6: targets, speed caps and the phase machine on scripted fish paths."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.behaviour import MODES, Behaviour
from controller.behaviour.approach import approach_side, approach_speed_cap_cm_s, approach_target
from controller.behaviour.lead import (LeadState, burst_target, first_corner_index, first_lead_corner,
                                       lead_speed_cap_cm_s)
from controller.behaviour.milling import milling_target
from controller.config import TanksideConfig, config_from_dict, load_config
from controller.geometry import Tank, milling_centre
from controller.metrics import carefulness_arrays, score_arrays
from controller.trial_log import Phase
from controller.world import Pose

CFG = TanksideConfig()
TANK = Tank.from_config(CFG.tank)
DT = CFG.dt_s
CORNERS = TANK.corner_targets(CFG.lead.corner_inset_cm)  # TR, BR, BL, TL


def make(mode: str = "competent", cfg: TanksideConfig = CFG, seed: int = 0) -> Behaviour:
    return Behaviour(cfg, mode, np.random.default_rng(seed), Tank.from_config(cfg.tank))


def run(b: Behaviour, fish_at, robot_at, n: int, t0: float = 0.0):
    """Step n times; fish_at(k) / robot_at(k) give (x, y, heading) or None. Returns the decisions."""
    out = []
    for k in range(n):
        f = fish_at(k)
        r = robot_at(k)
        out.append(b.step(None if f is None else Pose(*f), None if r is None else Pose(*r), t0 + k * DT))
    return out


def phase_events(decisions):
    return [e.text for d in decisions for e in d.events if e.type == "phase"]


# ---------------------------------------------------------------------------------------------- docs/method.md §5 target
def test_sign_check_spec5():
    # fish at the origin heading +x, robot at (0, 20), a = 1:
    # cross((1, 0), (0, 20)) = 20 > 0 -> s = +1, nu = +pi/2; g = (0, 6); g - r = (0, -14);
    # rotated +90 deg: (14, 0) -> tau = (14, 20): on the +x side of the robot.
    assert approach_side(0, 0, 0.0, 0, 20) == 1.0
    x, y = approach_target(0, 0, 0.0, 0, 20, 1.0, 6.0, math.pi / 2)
    assert x == pytest.approx(14.0) and y == pytest.approx(20.0)
    assert x > 0.0
    # mirrored: robot at (0, -20) is right of the fish, s = -1: g - r = (0, 14) rotated -90 deg = (14, 0)
    # -> (14, -20): a careful approach turns into the fish's direction of motion on both sides
    assert approach_side(0, 0, 0.0, 0, -20) == -1.0
    x, y = approach_target(0, 0, 0.0, 0, -20, 1.0, 6.0, math.pi / 2)
    assert x == pytest.approx(14.0) and y == pytest.approx(-20.0)


def test_approach_target_direct_and_intermediate():
    # a = 0: straight to g, 6 cm from the fish towards the robot: fish (10, 10), robot (10, 30) -> (10, 16)
    x, y = approach_target(10, 10, 1.0, 10, 30, 0.0, 6.0, math.pi / 2)
    assert (x, y) == pytest.approx((10.0, 16.0))
    # a = 0.528: nu = 0.528 * 90 = 47.52 deg (the paper's ~47 deg); fish heading +x, robot (0, 20):
    # g - r = (0, -14) rotated by 47.52 deg -> (14 sin 47.52, -14 cos 47.52) = (10.325, -9.454) -> (10.325, 10.546)
    x, y = approach_target(0, 0, 0.0, 0, 20, 0.528, 6.0, math.pi / 2)
    assert (x, y) == pytest.approx((10.325, 10.546), abs=1e-3)
    # distance from the robot is kept (a rotation about r): |tau - r| = 14
    assert math.hypot(x, y - 20) == pytest.approx(14.0)


def test_approach_heading_matters_for_side():
    # same positions, fish heading -x: the robot at (0, 20) is now on its right (s = -1), target at x < 0
    x, _ = approach_target(0, 0, math.pi, 0, 20, 1.0, 6.0, math.pi / 2)
    assert x == pytest.approx(-14.0)


@pytest.mark.parametrize("a, cap", [(0.0, 30.0), (1.0, 5.0), (0.528, 16.8), (0.5, 17.5)])
def test_approach_speed_cap(a, cap):
    # 30 * (1 - a + 0.2) / 1.2: a=0 -> 30; a=1 -> 30*0.2/1.2 = 5; a=.528 -> 30*.672/1.2 = 16.8; a=.5 -> 17.5
    assert approach_speed_cap_cm_s(a, 30.0, 0.2, 1.2) == pytest.approx(cap)


def test_fixed_mode_cap_and_lead_cap():
    b = make("fixed")
    b.start_trial(0.0)
    d = b.step(Pose(0, 0, 0), Pose(30, 0, 0), 0.0)
    assert d.phase == Phase.APPROACH
    assert d.carefulness == 0.528
    assert d.speed_cap_cm_s == pytest.approx(16.8)
    # lead: 30 * 0.8717 / 1.2 = 21.7925 cm/s
    ds = run(b, lambda k: (0, 0, 0), lambda k: (8, 0, 0), 60, t0=DT)
    assert ds[-1].phase == Phase.LEAD
    assert ds[-1].speed_cap_cm_s == pytest.approx(21.7925)
    assert ds[-1].carefulness == 0.528  # fixed reports its approach value in lead too


# ---------------------------------------------------------------------------------------------- phase machine
def test_within_12cm_for_2_1s_goes_to_lead():
    b = make()
    b.start_trial(0.0)
    # fish still at 10 cm from a still robot for 2.1 s (53 steps): the 51st step is 51 * 0.04 = 2.04 s > 2 s
    ds = run(b, lambda k: (0, 0, 0), lambda k: (10, 0, 0), 53)
    phases = [d.phase for d in ds]
    assert phases[:50] == [Phase.APPROACH] * 50  # 50 steps = 2.00 s: not more than 2 s yet
    assert phases[50:] == [Phase.LEAD] * 3
    assert phase_events(ds) == ["milling -> approach: trial started", "approach -> lead: fish within 12.0 cm for 2.04 s"]
    ev = [e for e in ds[50].events if e.type == "phase"][0]
    assert ev.t_s == pytest.approx(50 * DT)


def test_within_12cm_for_2s_only_stays_in_approach():
    b = make()
    b.start_trial(0.0)
    # 50 steps within, then the fish swims off to 13 cm: the within-timer resets
    ds = run(b, lambda k: (0, 0, 0) if k < 50 else (-3, 0, 0), lambda k: (10, 0, 0), 100)
    assert all(d.phase == Phase.APPROACH for d in ds)


def test_inside_6cm_stays_in_approach_until_back_between_6_and_12():
    b = make()
    b.start_trial(0.0)
    # 3 s at 5 cm (too close): stays in approach however long
    ds = run(b, lambda k: (0, 0, 0), lambda k: (5, 0, 0), 75)
    assert all(d.phase == Phase.APPROACH for d in ds)
    # back to 8 cm: within 12 cm for 76 steps = 3.04 s and not closer than 6 -> lead at once
    d = b.step(Pose(-3, 0, 0), Pose(5, 0, 0), 75 * DT)
    assert d.phase == Phase.LEAD
    assert "approach -> lead: fish within 12.0 cm for 3.04 s" in [e.text for e in d.events]


def _into_lead(b: Behaviour, robot=(10.0, 0.0)) -> None:
    b.start_trial(0.0)
    run(b, lambda k: (robot[0] - 8, robot[1], 0), lambda k: (*robot, 0), 51)
    assert b.phase == Phase.LEAD


def test_beyond_28cm_for_1_1s_in_lead_goes_back_to_approach():
    b = make()
    _into_lead(b)
    # fish 30 cm away for 1.1 s (28 steps): the 26th is 1.04 s > 1 s
    ds = run(b, lambda k: (-20, 0, 0), lambda k: (10, 0, 0), 28, t0=51 * DT)
    phases = [d.phase for d in ds]
    assert phases[:25] == [Phase.LEAD] * 25  # 25 steps = 1.00 s: not more than 1 s
    assert phases[25:] == [Phase.APPROACH] * 3
    assert phase_events(ds) == ["lead -> approach: fish beyond 28.0 cm for 1.04 s"]
    assert b.approach_count == 2


def test_beyond_28cm_briefly_stays_in_lead():
    b = make()
    _into_lead(b)
    # 20 steps far, 1 step near (resets the timer), 20 far: never 1 s in a row
    fish = lambda k: (0, 0, 0) if k == 20 else (-20, 0, 0)  # noqa: E731
    ds = run(b, fish, lambda k: (10, 0, 0), 41, t0=51 * DT)
    assert all(d.phase == Phase.LEAD for d in ds)


def test_lost_fish_holds_still_and_freezes_timers_and_scores():
    b = make()
    b.start_trial(0.0)
    # 40 steps within 12 cm, 20 lost, then 11 within: the lead switch comes at the 51st *valid* step
    fish = lambda k: None if 40 <= k < 60 else (0.0, 0.0, 0.0)  # noqa: E731
    ds = run(b, fish, lambda k: (10, 0, 0), 71)
    for d in ds[40:60]:
        assert d.target_cm is None
        assert d.avoidance_score == ds[39].avoidance_score and d.carefulness == ds[39].carefulness
    assert [d.phase for d in ds[:70]] == [Phase.APPROACH] * 70
    assert ds[70].phase == Phase.LEAD
    # robot lost too
    d = b.step(Pose(0, 0, 0), None, 71 * DT)
    assert d.target_cm is None and d.phase == Phase.LEAD


def test_corner_sequence_is_clockwise():
    # the robot jumps to each target; the fish stays 8 cm, later 3 cm, behind it. Robot starts at (0, 30),
    # angle 90 deg: the next corner clockwise is top-right (40, 40) at 45 deg, then BR, BL, TL, TR ...
    b = make()
    b.start_trial(0.0)
    rx, ry = 0.0, 30.0
    for k in range(51):
        b.step(Pose(rx - 8, ry, 0), Pose(rx, ry, 0), k * DT)
    assert b.phase == Phase.LEAD
    reached = []
    for k in range(51, 400):
        d = b.step(Pose(rx - 3, ry, 0), Pose(rx, ry, 0), k * DT)
        assert d.phase == Phase.LEAD
        x, y = d.target_cm
        step_len = math.hypot(x - rx, y - ry)
        assert step_len <= CFG.lead.burst_cm + 1e-9  # bursts of at most 15 cm
        rx, ry = x, y
        if (rx, ry) in CORNERS and (not reached or reached[-1] != (rx, ry)):
            reached.append((rx, ry))
    assert reached[:5] == [(40.0, 40.0), (40.0, -40.0), (-40.0, -40.0), (-40.0, 40.0), (40.0, 40.0)]
    # clockwise (y up): each corner's angle is 90 deg less than the previous one's
    angles = [math.degrees(math.atan2(y, x)) for x, y in reached[:4]]
    assert [round((a - b_) % 360) for a, b_ in zip(angles, angles[1:])] == [90, 90, 90]


@pytest.mark.parametrize(
    "robot, corner",
    [((0, 30), (40, 40)), ((30, 0), (40, -40)), ((0, -30), (-40, -40)), ((-30, 0), (-40, 40)),
     ((40, 40), (40, -40)), ((-41, 45), (40, 40)), ((-45, 41), (-40, 40))],
)
def test_first_corner_is_next_clockwise(robot, corner):
    # robot (30, 0): angle 0; clockwise distances: TR 45 -> 315 deg, BR -45 -> 45 deg: BR is next.
    # robot exactly at TR's direction: TR counts as passed -> BR.
    # (-41, 45): 132.3 deg, just past TL (135) -> TR next; (-45, 41): 137.7 deg, TL 2.7 deg ahead -> TL.
    assert CORNERS[first_corner_index(CORNERS, *robot)] == corner


def test_first_corner_away_from_the_fish_by_hand():
    # robot (0, 30): the next corner clockwise is TR (40, 40). Fish at (8, 30), on the way to TR: (40, 10) . (8, 0)
    # > 0, so with [lead] first_corner_away the next clockwise, BR (40, -40): (40, -70) . (8, 0) = 320 > 0 too,
    # then BL (-40, -40): (-40, -70) . (8, 0) = -320 <= 0 -> BL. Fish at (-8, 30), behind: TR itself.
    assert CORNERS[first_lead_corner(CORNERS, 0.0, 30.0, 8.0, 30.0, True)] == (-40, -40)
    assert CORNERS[first_lead_corner(CORNERS, 0.0, 30.0, -8.0, 30.0, True)] == (40, 40)
    # off, or the fish unknown: the next corner clockwise
    assert CORNERS[first_lead_corner(CORNERS, 0.0, 30.0, 8.0, 30.0, False)] == (40, 40)
    assert CORNERS[first_lead_corner(CORNERS, 0.0, 30.0, math.nan, math.nan, True)] == (40, 40)
    lead = LeadState(CORNERS, 15.0, 28.0, 1.0, (45.0, 45.0), first_away=True)
    lead.begin(0.0, 30.0, 8.0, 30.0)
    assert lead.corner == (-40, -40)


def test_burst_target_15cm_or_corner():
    # robot (0, 0) -> corner (40, 40): 15 / sqrt(3200) * (40, 40) = (10.6066, 10.6066)
    x, y, is_corner = burst_target(0, 0, 40, 40, 15.0)
    assert (x, y) == pytest.approx((10.6066, 10.6066), abs=1e-4) and not is_corner
    # closer than 15 cm: the corner itself
    assert burst_target(35, 35, 40, 40, 15.0) == (40, 40, True)


def test_lead_waits_for_fish_before_each_burst():
    lead = LeadState(CORNERS, 15.0, 28.0, 1.0, (45.0, 45.0))
    lead.begin(0.0, 0.0)  # next clockwise from angle 0 is BR (40, -40)
    t1 = lead.target(0.0, 0.0, 10.0)  # fish near: first burst
    assert t1 == pytest.approx((10.6066, -10.6066), abs=1e-4)
    # robot still on the way (2 cm short), fish far: the burst continues
    assert lead.target(t1[0] - 1.5, t1[1] + 1.5, 40.0) == t1
    # robot arrived, fish at 29 cm: wait (target held)
    assert lead.target(*t1, 29.0) == t1 and lead.waiting
    assert lead.target(*t1, 28.5) == t1
    # fish back within 28 cm: the next 15 cm burst
    t2 = lead.target(*t1, 27.0)
    assert not lead.waiting
    assert math.hypot(t2[0] - t1[0], t2[1] - t1[1]) == pytest.approx(15.0)


def test_lead_bursts_are_clamped_so_they_can_end():
    # robot outside the target margin (x = 48): the burst target is clamped to |x| <= 45 and reachable
    lead = LeadState(CORNERS, 15.0, 28.0, 1.0, (45.0, 45.0))
    lead.begin(48.0, 30.0)
    x, y = lead.target(48.0, 30.0, 5.0)
    assert abs(x) <= 45.0 and abs(y) <= 45.0


# ---------------------------------------------------------------------------------------------- docs/method.md §2 milling
def test_milling_target_on_circle_ahead():
    cx, cy = milling_centre(TANK, CFG.protocol)
    # door (-40.5, -40.5), normal (1, 1)/sqrt 2, 15 cm ahead: (-40.5 + 10.607, ...) = (-29.893, -29.893)
    assert (cx, cy) == pytest.approx((-29.8934, -29.8934), abs=1e-4)
    b = make()
    robot = Pose(cx + 10.0, cy, 0.0)  # on the circle at angle 0
    d = b.mill(robot, 0.0)
    assert d.phase == Phase.MILLING and d.speed_cap_cm_s == 8.0
    # lookahead 1 s at 8 cm/s on r = 10 cm: 0.8 rad counter-clockwise -> (cx + 10 cos .8, cy + 10 sin .8)
    assert d.target_cm == pytest.approx((cx + 6.9671, cy + 7.1736), abs=1e-4)
    assert d.events and d.events[0].text.startswith("start -> milling")
    assert milling_target(cx, cy + 20, cx, cy, 10.0, 0.8) == pytest.approx(
        (cx + 10 * math.cos(math.pi / 2 + 0.8), cy + 10 * math.sin(math.pi / 2 + 0.8)))
    assert b.mill(None, DT).target_cm is None
    assert b.mill(robot, 2 * DT).events == []  # announced once


def test_stop_and_events():
    b = make()
    b.mill(Pose(0, 0, 0), 0.0)
    b.start_trial(1.0)
    d = b.step(Pose(0, 0, 0), Pose(30, 0, 0), 1.0)
    assert d.events[0].text == "milling -> approach: trial started" and d.events[0].t_s == 1.0
    d = b.stop(5.0)
    assert d.phase == Phase.STOPPED and d.target_cm is None
    assert [e.text for e in d.events] == ["approach -> stopped: trial ended"]
    assert b.stop(5.04).events == []
    with pytest.raises(RuntimeError):
        b.step(Pose(0, 0, 0), Pose(30, 0, 0), 5.08)


def test_unknown_mode():
    with pytest.raises(ValueError, match="unknown mode"):
        make("bold")
    assert MODES == ("competent", "fixed", "random", "inverse")


# ---------------------------------------------------------------------------------------------- carefulness per mode
def _avoiding_fish(k):
    # the fish flees along -x at 12 cm/s (0.48 cm per step) from a robot following at 20 cm: e = 1 every step
    return (-0.48 * k, 0.0, math.pi)


def _chasing_robot(k):
    return (-0.48 * k + 20.0, 0.0, math.pi)


def test_competent_integrates_all_trial_long_and_matches_offline():
    b = make("competent")
    b.start_trial(0.0)
    n = 400
    ds = run(b, _avoiding_fish, _chasing_robot, n)
    a = [d.carefulness for d in ds]
    assert a[-1] > a[0] > 0.5 - 1e-9  # avoidance score rises above 0.5 -> carefulness rises
    # identical to the offline computation over the same path
    f = np.array([_avoiding_fish(k)[:2] for k in range(n)])
    r = np.array([_chasing_robot(k)[:2] for k in range(n)])
    arr = score_arrays(f, r, CFG.metrics, DT)
    assert np.array_equal(np.array([d.avoidance_score for d in ds]), arr["avoidance"])
    assert np.array_equal(np.array([d.follow_score for d in ds]), arr["follow"])
    assert np.array_equal(np.array(a), carefulness_arrays(arr["avoidance"], arr["updated"], CFG.carefulness, DT))


def test_inverse_goes_the_other_way():
    b = make("inverse")
    b.start_trial(0.0)
    ds = run(b, _avoiding_fish, _chasing_robot, 400)
    assert ds[-1].avoidance_score > 0.5 and ds[-1].carefulness < 0.5


def test_competent_keeps_integrating_in_lead():
    b = make("competent")
    _into_lead(b)
    before = b.policy.value
    run(b, _avoiding_fish, lambda k: (-0.48 * k + 10.0, 0.0, math.pi), 20, t0=51 * DT)
    assert b.phase == Phase.LEAD and b.policy.value != before


def test_printed_form_option_collapses_in_the_machine():
    cfg = config_from_dict({"carefulness": {"form": "printed"}})
    b = make("competent", cfg)
    b.start_trial(0.0)
    ds = run(b, _avoiding_fish, _chasing_robot, 125)  # 5 s of strong avoidance
    assert ds[-1].avoidance_score > 0.5
    assert ds[-1].carefulness < 0.03  # (E - 0.5) * dt <= 0.02: collapsed


def test_random_mode_draws_per_approach_and_reports_last_in_lead():
    b = make("random", seed=3)
    b.start_trial(0.0)
    d0 = b.step(Pose(0, 0, 0), Pose(8, 0, 0), 0.0)
    drawn = [e for e in d0.events if e.type == "carefulness"]
    assert len(drawn) == 1
    a0 = d0.carefulness
    assert a0 == pytest.approx((b.policy.draws[0] + 0.5) / 10)  # the drawn bin's centre
    ds = run(b, lambda k: (0, 0, 0), lambda k: (8, 0, 0), 60, t0=DT)
    assert ds[-1].phase == Phase.LEAD and ds[-1].carefulness == a0
    assert all(d.carefulness == a0 for d in ds)
    assert ds[0].speed_cap_cm_s == pytest.approx(30 * (1 - a0 + 0.2) / 1.2)


def test_a_decision_carries_only_the_events_of_its_own_step():
    b = make()
    b.start_trial(0.0)
    first = b.step(Pose(0, 0, 0), Pose(20, 0, 0), 0.0)
    second = b.step(Pose(0, 0, 0), Pose(20, 0, 0), DT)
    assert [(e.type, e.t_s) for e in first.events] == [("phase", 0.0)] and "trial started" in first.events[0].text
    assert second.events == [] and first.events is not second.events
    assert len(first.events) == 1  # the next step did not add to the list the first decision handed out


# ---------------------------------------------------------------------------------------------- properties
pos = st.floats(-50, 50)
heading = st.floats(-10, 10)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(MODES), st.lists(st.tuples(pos, pos, heading, pos, pos), min_size=1, max_size=80),
       st.integers(0, 2**32 - 1))
def test_targets_inside_tank_and_scores_in_range(mode, path, seed):
    b = make(mode, seed=seed)
    lim = TANK.half_width_cm - CFG.robot.target_margin_cm
    d = b.mill(Pose(path[0][3], path[0][4], 0.0), 0.0)
    assert abs(d.target_cm[0]) <= lim and abs(d.target_cm[1]) <= lim
    b.start_trial(0.0)
    for k, (fx, fy, fh, rx, ry) in enumerate(path):
        d = b.step(Pose(fx, fy, fh), Pose(rx, ry, 0.0), k * DT)
        x, y = d.target_cm
        assert -lim <= x <= lim and -lim <= y <= lim
        for v in (d.carefulness, d.avoidance_score, d.follow_score):
            assert 0.0 <= v <= 1.0
        assert d.speed_cap_cm_s > 0.0


@settings(max_examples=200, deadline=None)
@given(pos, pos, heading, pos, pos, st.sampled_from(["fixed", "competent"]))
def test_machine_target_is_spec5_target(fx, fy, fh, rx, ry, mode):
    # the machine's approach target and cap are the pure functions' (clamped): equal, not close
    b = make(mode)
    b.start_trial(0.0)
    d = b.step(Pose(fx, fy, fh), Pose(rx, ry, 0.0), 0.0)
    assert d.phase == Phase.APPROACH
    x, y = approach_target(fx, fy, fh, rx, ry, d.carefulness, CFG.approach.target_distance_cm, CFG.approach.max_turn_rad)
    assert d.target_cm == TANK.clamp(x, y, CFG.robot.target_margin_cm)
    a = CFG.approach
    assert d.speed_cap_cm_s == approach_speed_cap_cm_s(d.carefulness, a.v_max_cm_s, a.speed_base, a.speed_normaliser)


def test_the_step_that_changes_phase_takes_the_new_phase_target():
    # approach -> lead: the switching step's target is the first lead burst (15 cm towards the next corner
    # clockwise from the robot, docs/method.md §6), not an approach target
    b = make("random", seed=4)
    b.start_trial(0.0)
    ds = run(b, lambda k: (2, 0, 0), lambda k: (10, 0, 0), 51)
    assert ds[50].phase == Phase.LEAD and ds[49].phase == Phase.APPROACH
    # robot (10, 0) at angle 0: next corner clockwise BR (40, -40); 15 cm along (30, -40)/50 -> (19, -12)
    assert ds[50].target_cm == pytest.approx((19.0, -12.0))
    assert ds[50].speed_cap_cm_s == pytest.approx(lead_speed_cap_cm_s(30.0, 0.8717, 1.2))
    # lead -> approach: the switching step's target and cap use the carefulness drawn for the new approach
    ds = run(b, lambda k: (-20, 0, 0.5), lambda k: (10, 0, 0), 26, t0=51 * DT)
    d = ds[25]
    assert d.phase == Phase.APPROACH and ds[24].phase == Phase.LEAD
    drawn = [e for e in d.events if e.type == "carefulness"]
    assert [e.type for e in d.events] == ["phase", "carefulness"] and drawn[0].text.startswith("approach 2:")
    a_new = (b.policy.draws[1] + 0.5) / 10
    assert d.carefulness == a_new
    x, y = approach_target(-20, 0, 0.5, 10, 0, a_new, 6.0, math.pi / 2)
    assert d.target_cm == TANK.clamp(x, y, CFG.robot.target_margin_cm)
    assert d.speed_cap_cm_s == approach_speed_cap_cm_s(a_new, 30.0, 0.2, 1.2)


def test_lead_speed_cap():
    # docs/method.md §6: 30 * 0.8717 / 1.2 = 21.7925 cm/s
    assert lead_speed_cap_cm_s(30.0, 0.8717, 1.2) == pytest.approx(21.7925)


def test_printed_form_in_the_machine_matches_offline():
    cfg = config_from_dict({"carefulness": {"form": "printed"}})
    b = make("inverse", cfg)
    b.start_trial(0.0)
    n = 200
    ds = run(b, _avoiding_fish, _chasing_robot, n)
    f = np.array([_avoiding_fish(k)[:2] for k in range(n)])
    r = np.array([_chasing_robot(k)[:2] for k in range(n)])
    arr = score_arrays(f, r, cfg.metrics, DT)
    expected = carefulness_arrays(arr["avoidance"], arr["updated"], cfg.carefulness, DT, inverse=True)
    assert np.array_equal(np.array([d.carefulness for d in ds]), expected)


def test_nan_poses_are_lost_and_nan_heading_gives_a_finite_target():
    b = make()
    b.start_trial(0.0)
    d0 = b.step(Pose(0, 0, 0), Pose(20, 0, 0), 0.0)
    d = b.step(Pose(float("nan"), 0, 0), Pose(20, 0, 0), DT)
    assert d.target_cm is None and d.avoidance_score == d0.avoidance_score
    d = b.step(Pose(0, 0, float("nan")), Pose(20, 0, 0), 2 * DT)
    assert d.target_cm is not None and all(math.isfinite(v) for v in d.target_cm)


def test_random_mode_corrects_chi_with_the_approach_duration():
    # random_correction "approach": approach from t = 0 to the lead switch at t = 50 * 0.04 = 2.0 s: chi_k
    # drops by 2.0 / 600
    cfg = load_config(overrides={"carefulness": {"random_correction": "approach"}})
    b = make("random", cfg, seed=9)
    b.start_trial(0.0)
    k = b.policy.bin
    before = b.policy.chi[k]
    run(b, lambda k_: (0, 0, 0), lambda k_: (8, 0, 0), 51)
    assert b.phase == Phase.LEAD
    assert b.policy.chi[k] == pytest.approx(before - 2.0 / 600)


def test_random_mode_corrects_chi_with_the_time_held_before_the_next_draw():
    # random_correction "held" (the default, docs/method.md §4): nothing at the lead switch (2.0 s); the fish
    # then 40 cm away: once it has been beyond 28 cm for more than 1 s the next approach begins (at t_draw),
    # and chi_k drops by t_draw / 600 (the time since bin k was drawn at 0) just before that draw
    b = make("random", seed=9)
    b.start_trial(0.0)
    k = b.policy.bin
    before = b.policy.chi[k]
    run(b, lambda k_: (0, 0, 0), lambda k_: (8, 0, 0), 51)
    assert b.phase == Phase.LEAD
    assert b.policy.chi[k] == before
    out = run(b, lambda k_: (40, 0, 0), lambda k_: (0, 0, 0), 40, t0=51 * DT)
    starts = [i for i, d in enumerate(out) if d.phase == Phase.APPROACH]
    assert starts, "the fish was not lost"
    t_draw = (51 + starts[0]) * DT
    assert b.policy.draws[0] == k and len(b.policy.draws) == 2
    assert b.policy.chi[k] == pytest.approx(max(0.0, before - t_draw / 600))
