"""The simulated guppy (docs/method.md §11): formulas by hand, avoidance that depends on the approach, boldness,
the tank walls and the closed start box."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.config import TanksideConfig
from controller.metrics import ScoreState
from controller.sim.guppy_formulas import (
    bout_end_rate_per_s,
    bout_start_rate_per_s,
    catch_up_kick_factor,
    alignment_turn_rad,
    attraction_turn_rad,
    escape_hazard_per_s,
    kick_duration_s,
    wall_turn_rad,
)
from controller.sim.population import draw_population, draw_traits, tolerance_from_boldness
from controller.sim.world import SimulatedWorld

CFG = TanksideConfig()
DT = CFG.dt_s


# -- formulas, hand-worked -------------------------------------------------------------------------
def test_kick_duration_calovi():
    # u1 = u2 = 1: ln 1 = 0 -> tau_min = 0.2 s
    assert kick_duration_s(0.2, 0.525, 1.0, 1.0) == pytest.approx(0.2)
    # u1 = u2 = e^-1: ln(e^-2) = -2 -> 0.2 + (0.525 - 0.2) / 2 * 2 = 0.525 s
    assert kick_duration_s(0.2, 0.525, math.exp(-1), math.exp(-1)) == pytest.approx(0.525)
    # the mean over uniform draws is tau_mean (-ln(u1 u2) has mean 2)
    rng = np.random.default_rng(0)
    taus = [kick_duration_s(0.2, 0.525, 1 - rng.random(), 1 - rng.random()) for _ in range(20000)]
    assert np.mean(taus) == pytest.approx(0.525, abs=0.01)


def test_wall_term_hand_worked_and_sign():
    # r_w = l_w = 6, theta_w = pi/2: 0.23 * e^-1 * 1 * (1 + 0.7 cos pi) = 0.23 * 0.36788 * 0.3 = 0.025384
    assert wall_turn_rad(0.23, 6.0, 0.7, 6.0, math.pi / 2) == pytest.approx(0.025384, abs=1e-6)
    # theta_w = pi/4: sin = 0.70711, cos(pi/2) = 0 -> 0.23 * 0.367879 * 0.707107 = 0.059830
    assert wall_turn_rad(0.23, 6.0, 0.7, 6.0, math.pi / 4) == pytest.approx(0.059830, abs=1e-6)
    # sign: fish at x = 45 heading +y has the wall x = +50 on its right; theta_w = pi/2 - 0 > 0 -> turns
    # counter-clockwise, i.e. left, away from the wall
    assert wall_turn_rad(0.23, 6.0, 0.7, 5.0, math.pi / 2 - 0.0) > 0
    # heading straight at the wall: sin 0 = 0, no preferred side
    assert wall_turn_rad(0.23, 6.0, 0.7, 5.0, 0.0) == 0.0


def test_social_terms_hand_worked():
    # attraction: 0.3 * (13 - 3) / 3 / (1 + (13/20)^2) * sin(pi/2) = 1.0 / 1.4225 = 0.702988
    assert attraction_turn_rad(0.3, 3.0, 20.0, 13.0, math.pi / 2) == pytest.approx(0.702988, abs=1e-6)
    # closer than d0 it repels: d = 2 -> (2 - 3) / 3 < 0
    assert attraction_turn_rad(0.3, 3.0, 20.0, 2.0, math.pi / 2) < 0
    # alignment: 0.3 * exp(-(10/10)^2) * sin(pi/2) = 0.110364
    assert alignment_turn_rad(0.3, 10.0, 10.0, math.pi / 2) == pytest.approx(0.110364, abs=1e-6)


def test_escape_hazard_hand_worked():
    # 6 * 0.5^2 * (20 - 10) / 8 * 1^2 * 1 = 1.875 per s
    args = dict(rate_per_s=6.0, zone_rate_per_s=2.0, closeness=0.5, approach_cm_s=20.0, tolerance_cm_s=10.0,
                speed_scale_cm_s=8.0, directness=1.0, power=2.0, zone_ratio=1.0, in_zone=False,
                sensitisation=2.0, wariness=0.0)
    assert escape_hazard_per_s(**args) == pytest.approx(1.875)
    # directness 0.5: x 0.25 -> 0.46875; inside the zone: + 2 * 0.5 = 1.46875; wariness 0.5: x 2 = 2.9375
    args["directness"] = 0.5
    assert escape_hazard_per_s(**args) == pytest.approx(0.46875)
    args["in_zone"] = True
    assert escape_hazard_per_s(**args) == pytest.approx(1.46875)
    # the zone hazard graded by the intrusion speed: u = 20 of 40 cm/s -> 2 * 0.5 * 0.5 = 0.5 (+ 0.46875);
    # at or above 20 cm/s (or with the grading off, 0) the full zone term again
    assert escape_hazard_per_s(**args, zone_speed_cm_s=40.0) == pytest.approx(0.96875)
    assert escape_hazard_per_s(**args, zone_speed_cm_s=20.0) == pytest.approx(1.46875)
    assert escape_hazard_per_s(**args, zone_speed_cm_s=0.0) == pytest.approx(1.46875)
    args["wariness"] = 0.5
    assert escape_hazard_per_s(**args) == pytest.approx(2.9375)
    # in a following bout x follow_escape_factor: 0.25 -> 0.734375; outside a bout the factor does nothing
    assert escape_hazard_per_s(**args, following=True, follow_factor=0.25) == pytest.approx(0.734375)
    assert escape_hazard_per_s(**args, following=False, follow_factor=0.25) == pytest.approx(2.9375)
    assert escape_hazard_per_s(**args, following=True, follow_factor=0.0) == 0.0
    # slower than tolerated and outside the zone: no hazard; moving away (directness <= 0): none
    args.update(approach_cm_s=9.0, in_zone=False, wariness=0.0)
    assert escape_hazard_per_s(**args) == 0.0
    args.update(approach_cm_s=20.0, directness=-0.5, in_zone=True)
    assert escape_hazard_per_s(**args) == 0.0


def test_tolerance_grows_with_boldness():
    g = CFG.guppy
    assert tolerance_from_boldness(g, 0.0) == g.tolerance_shy_cm_s
    assert tolerance_from_boldness(g, 1.0) == g.tolerance_bold_cm_s
    assert tolerance_from_boldness(g, 0.25) < tolerance_from_boldness(g, 0.75)


def test_population_is_seeded_and_varied():
    a = draw_population(CFG.guppy, np.random.default_rng(5), 30)
    b = draw_population(CFG.guppy, np.random.default_rng(5), 30)
    assert a == b
    bold = [t.boldness for t in a]
    assert 0.0 <= min(bold) and max(bold) <= 1.0 and np.std(bold) > 0.1
    assert np.std([t.kick_speed_cm_s for t in a]) > 0.5


# -- approaches ------------------------------------------------------------------------------------
def scripted_approach(seed: int, carefulness: float, boldness: float | None = None, duration_s: float = 25.0,
                      cfg: TanksideConfig = CFG):
    """The docs/method.md §5 approach with a fixed carefulness a, driven by the simulated robot from 30 cm away.

    Target: 6 cm from the fish towards the robot, rotated about the robot by a * pi/2 towards the fish's
    direction of motion; cap 30 * (1 - a + 0.2) / 1.2 cm/s (a = 0: 30 cm/s head-on, a = 1: 5 cm/s oblique).
    Returns (mean avoidance score E_t of docs/method.md §3, number of escapes, the fish).
    """
    traits = [draw_traits(cfg.guppy, np.random.default_rng(seed + 10_000), boldness=boldness)]
    probe = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=False, fish_in_box=False,
                           traits=traits)
    fx, fy = probe.fish[0].x_cm, probe.fish[0].y_cm
    ang = math.atan2(-fy, -fx)
    rx, ry = probe.tank.clamp(fx + 30 * math.cos(ang), fy + 30 * math.sin(ang), 6.0)
    w = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=False,
                       traits=traits, robot_start=(rx, ry, math.atan2(fy - ry, fx - rx)))
    scores = ScoreState(cfg.metrics, DT)
    cap = 30.0 * (1 - carefulness + 0.2) / 1.2
    e_sum = 0.0
    n = int(duration_s / DT)
    for _ in range(n):
        o = w.observe()
        f, r = o.fish[0], o.robot
        scores.update(f.x_cm, f.y_cm, r.x_cm, r.y_cm)
        e_sum += scores.avoidance
        dx, dy = r.x_cm - f.x_cm, r.y_cm - f.y_cm
        d = math.hypot(dx, dy) + 1e-9
        gx, gy = f.x_cm + 6 * dx / d, f.y_cm + 6 * dy / d
        side = 1.0 if math.cos(f.heading_rad) * dy - math.sin(f.heading_rad) * dx > 0 else -1.0
        nu = carefulness * math.pi / 2 * side
        c, s = math.cos(nu), math.sin(nu)
        vx, vy = gx - r.x_cm, gy - r.y_cm
        w.command((r.x_cm + c * vx - s * vy, r.y_cm + s * vx + c * vy), cap)
        w.advance()
    return e_sum / n, w.fish[0].escapes, w.fish[0]


def test_fast_direct_approach_draws_more_avoidance_than_slow_oblique():
    seeds = range(24)
    fast = [scripted_approach(s, 0.0) for s in seeds]
    slow = [scripted_approach(s, 1.0) for s in seeds]
    e_fast = np.array([r[0] for r in fast])
    e_slow = np.array([r[0] for r in slow])
    esc_fast = np.array([r[1] for r in fast])
    esc_slow = np.array([r[1] for r in slow])
    # the docs/method.md §3 avoidance score: clearly higher on average and for most fish
    assert e_fast.mean() > e_slow.mean() + 0.1
    assert (e_fast > e_slow).mean() >= 0.75
    # escapes: several per fast approach, rare in slow ones
    assert esc_fast.mean() > 3 * esc_slow.mean() + 1.0
    # and the memory: fish approached hard end up warier (less interested in the replica)
    assert np.mean([r[2].wariness for r in fast]) > 2 * np.mean([r[2].wariness for r in slow])
    assert np.mean([r[2].interest_now() for r in fast]) < np.mean([r[2].interest_now() for r in slow])
    # and the unease: approached faster than they tolerate, the fish are far more uneasy
    assert np.mean([r[2].unease for r in fast]) > 3 * np.mean([r[2].unease for r in slow])


def test_bolder_fish_tolerate_faster_approaches():
    """docs/guppy-model.md: a fish's tolerated approach speed grows with its boldness (tolerance_shy_cm_s at
    boldness 0 to tolerance_bold_cm_s at 1), so the speed term of the escape hazard spares bold fish. The
    fitted defaults spread the tolerance over only 3.4-8.9 cm/s and have a zone term (which does not depend on
    boldness), so the mechanism is checked with a wide spread, a 25 cm threat range and the zone term off."""
    cfg = TanksideConfig(guppy={**CFG.guppy.model_dump(), "tolerance_shy_cm_s": 4.0, "tolerance_bold_cm_s": 20.0,
                                "zone_escape_rate_per_s": 0.0, "threat_range_cm": 25.0, "escape_rate_per_s": 3.0})
    seeds = range(24)
    # a moderately fast approach (a = 0.3: 22.5 cm/s); the same fish but for boldness
    shy = np.array([scripted_approach(s, 0.3, boldness=0.1, cfg=cfg)[1] for s in seeds])
    bold = np.array([scripted_approach(s, 0.3, boldness=0.9, cfg=cfg)[1] for s in seeds])
    assert shy.mean() > 2 * bold.mean() + 1.0
    assert (shy >= bold).mean() >= 0.8
    # the fitted defaults keep the direction, if weakly
    shy = np.array([scripted_approach(s, 0.3, boldness=0.1)[1] for s in seeds])
    bold = np.array([scripted_approach(s, 0.3, boldness=0.9)[1] for s in seeds])
    assert shy.mean() > bold.mean()


def test_personal_zone_grows_while_intruded_and_shrinks_otherwise():
    g = CFG.guppy
    traits = [draw_traits(g, np.random.default_rng(1), boldness=0.5)]
    w = SimulatedWorld(CFG, np.random.default_rng(1), n_fish=1, with_robot=False, fish_in_box=False, traits=traits)
    f = w.fish[0]
    f.x_cm, f.y_cm, f.speed_cm_s = 1.0, 0.0, 0.0
    f.kick_left = 100.0  # no kick during the check
    f.refr_left = 100.0  # and no escape
    f.zone_factor = z0 = 0.5
    # robot at the origin moving towards the fish faster than zone_intrusion_speed_cm_s, inside the zone:
    # x zone_grow per step
    f.step(True, 0.0, 0.0, g.zone_intrusion_speed_cm_s + 2.0, 0.0, 0.0)
    assert f.zone_factor == pytest.approx(min(g.zone_factor_max, z0 * traits[0].zone_grow))
    # inside but not coming closer (a fish that swims up to a resting replica): x zone_shrink
    z1 = f.zone_factor
    f.step(True, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert f.zone_factor == pytest.approx(max(g.zone_factor_min, z1 * g.zone_shrink))
    # far away: x zone_shrink per step, down to the minimum
    for _ in range(500):
        f.step(True, -45.0, -45.0, 5.0, 5.0, 0.8)
    assert f.zone_factor == pytest.approx(g.zone_factor_min)


def test_coasting_and_sliding_along_a_tank_wall_by_hand():
    g = CFG.guppy
    w = SimulatedWorld(CFG, np.random.default_rng(1), n_fish=1, with_robot=False, fish_in_box=False)
    f = w.fish[0]
    f.kick_left = 100.0  # no kick during the check
    f.turn_left = 0
    lim = w.tank.half_width_cm - g.wall_clearance_cm  # 50 - 1.767 = 48.233 cm
    # in open water: the speed coasts down by exp(-dt / coast_decay_s) and the fish moves v dt along its heading
    f.x_cm, f.y_cm, f.heading_rad, f.speed_cm_s = 0.0, 0.0, 0.0, 20.0
    f.step(False, 0.0, 0.0, 0.0, 0.0, 0.0)
    v = 20.0 * math.exp(-DT / g.coast_decay_s)  # 20 * exp(-0.05) = 19.025 cm/s
    assert f.speed_cm_s == pytest.approx(v) and f.x_cm == pytest.approx(v * DT) and f.y_cm == 0.0
    # heading 0.1 rad (slightly up) into the +x wall: stopped at the clearance, heading along the wall (up),
    # turned wall_deflection_rad away from it: pi/2 + 0.3
    f.x_cm, f.y_cm, f.heading_rad, f.speed_cm_s = lim - 0.1, 0.0, 0.1, 20.0
    f.step(False, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert f.x_cm == lim and f.heading_rad == pytest.approx(0.5 * math.pi + g.wall_deflection_rad)
    # heading -0.1 rad (slightly down) into the same wall: down along it, again turned away: -pi/2 - 0.3
    f.x_cm, f.y_cm, f.heading_rad, f.speed_cm_s = lim - 0.1, 0.0, -0.1, 20.0
    f.step(False, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert f.x_cm == lim and f.heading_rad == pytest.approx(-0.5 * math.pi - g.wall_deflection_rad)


def test_interest_fades_over_the_trial():
    w = SimulatedWorld(CFG, np.random.default_rng(3), n_fish=1, with_robot=False, fish_in_box=False)
    f = w.fish[0]
    f.unease = 0.0  # the habituation alone (a fish's unease on leaving the box fades within seconds)
    i0 = f.interest_now()
    for _ in range(int(180 / DT)):
        w.advance()
    i3 = f.interest_now()
    for _ in range(int(420 / DT)):
        w.advance()
    i10 = f.interest_now()
    assert i0 > i3 > i10 >= f.traits.interest0 * CFG.guppy.interest_floor * f.calm_now() - 1e-12


# -- walls and the box -----------------------------------------------------------------------------
@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31), n_fish=st.integers(1, 4), in_box=st.booleans(),
       targets=st.lists(st.tuples(st.floats(-70, 70), st.floats(-70, 70), st.floats(0, 40)), min_size=1, max_size=5))
def test_fish_never_leave_the_tank(seed, n_fish, in_box, targets):
    w = SimulatedWorld(CFG, np.random.default_rng(seed), n_fish=n_fish, with_robot=True, fish_in_box=in_box)
    w.set_door_open(True)
    lim = 50.0 - CFG.guppy.wall_clearance_cm + 1e-9
    for tx, ty, cap in targets:
        w.command((tx, ty), cap)
        for _ in range(100):
            w.advance()
            for f in w.fish:
                assert abs(f.x_cm) <= lim and abs(f.y_cm) <= lim
                assert math.isfinite(f.heading_rad) and f.speed_cm_s >= 0.0


def test_fish_stays_in_the_closed_box():
    for seed in range(10):
        w = SimulatedWorld(CFG, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=True)
        tank = w.tank
        for _ in range(int(90 / DT)):
            w.advance()
            f = w.fish[0]
            assert tank.box_depth(f.x_cm, f.y_cm) > 0.0, f"seed {seed}: fish left the closed box"
        # removing the lid alone does not open the box
        w.remove_lid()
        for _ in range(int(30 / DT)):
            w.advance()
            assert tank.box_depth(w.fish[0].x_cm, w.fish[0].y_cm) > 0.0


# -- bodies do not overlap ----------------------------------------------------------------------------
def test_axis_gap_by_hand():
    from controller.sim.hard_core import axis_gap_cm

    # side by side: A along x at (0, 0), B along x at (0, 1), half lengths 1 -> 1 cm apart, B -> A is (0, -1)
    g, ex, ey = axis_gap_cm(0, 0, 1, 0, 1, 0, 1, 1, 0, 1)
    assert g == pytest.approx(1.0) and (ex, ey) == pytest.approx((0.0, -1.0))
    # end to side: A's tip (1, 0), B along y at (3, 0): 2 cm, from B towards A (-1, 0)
    g, ex, ey = axis_gap_cm(0, 0, 1, 0, 1, 3, 0, 0, 1, 1)
    assert g == pytest.approx(2.0) and (ex, ey) == pytest.approx((-1.0, 0.0))
    # tip to tip, skewed: A from (-1, 0) to (1, 0), B at (2, 2) along 45 deg, half sqrt 2: its end (1, 1)
    # lies 1 cm above A's tip (1, 0)
    s = math.sqrt(0.5)
    g, ex, ey = axis_gap_cm(0, 0, 1, 0, 1, 2, 2, s, s, math.sqrt(2))
    assert g == pytest.approx(1.0) and (ex, ey) == pytest.approx((0.0, -1.0))
    # crossing at the centres: 0
    assert axis_gap_cm(0, 0, 1, 0, 1, 0, 0, 0, 1, 1)[0] == 0.0


def test_repulsion_turn_by_hand():
    from controller.sim.guppy_formulas import repulsion_turn_rad

    # gamma 0.6, range 3, body at 1.5 cm on the left (psi = +90 deg): -0.6 * (1 - 0.5) * 1 = -0.3 (turn right)
    assert repulsion_turn_rad(0.6, 3.0, 1.5, math.pi / 2) == pytest.approx(-0.3)
    assert repulsion_turn_rad(0.6, 3.0, 3.5, math.pi / 2) == 0.0


@pytest.mark.parametrize("in_box", [True, False])
def test_bodies_at_most_touch(in_box):
    """Three fish and the replica: the hard core keeps every pair of body axes (capsules) apart, also
    crowded in the closed start box; the pushes never move a fish through the box's wall."""
    from controller.sim.hard_core import axis_gap_cm

    w = SimulatedWorld(CFG, np.random.default_rng(3), n_fish=3, with_robot=True, fish_in_box=in_box)
    tank = w.tank
    worst = 0.0
    deep = pairs = 0
    for k in range(int(60 / DT)):
        if not in_box:
            w.command((20.0 * math.cos(k * 0.01), 20.0 * math.sin(k * 0.01)), 10.0)
        w.advance()
        f = w.fish
        for i in range(3):
            a = f[i]
            if in_box:
                assert tank.box_depth(a.x_cm, a.y_cm) > 0.0
            for b in f[i + 1:]:
                g = axis_gap_cm(a.x_cm, a.y_cm, math.cos(a.body_heading_rad), math.sin(a.body_heading_rad),
                                a.core_half_cm, b.x_cm, b.y_cm, math.cos(b.body_heading_rad),
                                math.sin(b.body_heading_rad), b.core_half_cm)[0]
                overlap = a.core_radius_cm + b.core_radius_cm - g
                worst = max(worst, overlap)
                deep += overlap > 0.2
                pairs += 1
    assert w.contacts > 0  # they did meet
    # at most touching: overlaps deeper than 0.2 cm are rare and brief (when two axes cross, the overlap is
    # undone over a few steps at contact_push_speed_cm_s rather than by a jump)
    assert deep < 0.05 * pairs
    assert worst < 1.5 * CFG.guppy.contact_distance_cm


def _following_fish(match: float):
    cfg = TanksideConfig.model_validate({"guppy": {"follow_speed_match": match}})
    traits = [draw_traits(cfg.guppy, np.random.default_rng(5), boldness=0.5)]
    w = SimulatedWorld(cfg, np.random.default_rng(5), n_fish=1, with_robot=False, fish_in_box=False, traits=traits)
    f = w.fish[0]
    f.following = True
    return cfg, f


def test_speed_matching_with_the_replica_by_hand():
    """docs/guppy-model.md: in a bout, a kick faster than the catch-up speed follow_gain (d - d0) + |v_robot|
    is pulled down to it by follow_speed_match; a slower kick is raised to it (replica ahead, beyond d0)."""
    cfg, f = _following_fish(0.75)
    g = cfg.guppy
    d0 = max(g.follow_distance_cm, f.zone_radius_cm)
    # caught up (d = d0) behind a replica at rest: catch-up speed 0, a 12 cm/s kick -> 12 - 0.75 * 12 = 3
    _, v0 = f.replica.attraction_to_replica(0.0, 12.0, d0, 0.0, 0.5, 0.0, 0.0, 0.0)
    assert v0 == pytest.approx(3.0)
    # 2 cm beyond d0, the replica ahead moving at 4 cm/s: catch-up follow_gain * 2 + 4 (0.368 cm/s per cm:
    # 4.736 cm/s)
    catch = g.follow_gain_per_s * 2.0 + 4.0
    _, v0 = f.replica.attraction_to_replica(0.0, 12.0, d0 + 2.0, 0.0, 0.5, 4.0, 0.0, 0.0)
    assert v0 == pytest.approx(12.0 - 0.75 * (12.0 - catch))
    _, v0 = f.replica.attraction_to_replica(0.0, 3.0, d0 + 2.0, 0.0, 0.5, 4.0, 0.0, 0.0)
    assert v0 == pytest.approx(catch)
    # without matching (0) the fast kick stays; outside a bout nothing is matched
    _, f0 = _following_fish(0.0)
    assert f0.replica.attraction_to_replica(0.0, 12.0, d0, 0.0, 0.5, 0.0, 0.0, 0.0)[1] == 12.0
    f.following = False
    assert f.replica.attraction_to_replica(0.0, 12.0, 40.0, 0.0, 0.5, 0.0, 0.0, 0.0)[1] == 12.0


def test_catch_up_kick_factor_by_hand():
    """docs/guppy-model.md: with follow_coast_pace the catch-up speed is the mean over the coming kick. Decay
    0.9 per step over a kick of 2 steps: mean 0.9 (1 - 0.81) / (2 x 0.1) = 0.855, so the kick is 1 / 0.855 of the
    catch-up speed; half paced: 1 / (0.5 + 0.5 x 0.855); off: 1."""
    assert catch_up_kick_factor(1.0, 0.9, 0.08, 0.04) == pytest.approx(1.0 / 0.855)
    assert catch_up_kick_factor(0.5, 0.9, 0.08, 0.04) == pytest.approx(1.0 / 0.9275)
    assert catch_up_kick_factor(0.0, 0.9, 0.08, 0.04) == 1.0
    # a kick shorter than one step counts as one step: the speed of that step, decay x kick speed
    assert catch_up_kick_factor(1.0, 0.9, 0.01, 0.04) == pytest.approx(1.0 / 0.9)


def test_a_paced_follower_keeps_up_with_a_moving_replica():
    """docs/guppy-model.md: a following fish behind a replica at 8 cm/s kicks so that it averages the catch-up
    speed over the kick (follow_coast_pace 1), so it keeps up where the unpaced one falls behind."""
    cfg = TanksideConfig.model_validate({"guppy": {"follow_coast_pace": 1.0}})
    traits = [draw_traits(cfg.guppy, np.random.default_rng(5), boldness=0.5)]
    w = SimulatedWorld(cfg, np.random.default_rng(5), n_fish=1, with_robot=False, fish_in_box=False, traits=traits)
    f = w.fish[0]
    f.following = True
    d0 = max(cfg.guppy.follow_distance_cm, f.zone_radius_cm)
    f.kick_left = 0.52
    catch = cfg.guppy.follow_gain_per_s * 2.0 + 8.0
    factor = catch_up_kick_factor(1.0, f.p.decay, 0.52, f.p.dt_s)
    assert factor > 1.3
    _, v0 = f.replica.attraction_to_replica(0.0, 3.0, d0 + 2.0, 0.0, 0.5, 8.0, 0.0, 0.0)
    assert v0 == pytest.approx(min(catch * factor, cfg.guppy.follow_speed_max_cm_s))


def test_too_close_to_the_replica_the_fish_drifts_back_by_hand():
    """docs/guppy-model.md: the catch-up speed is follow_gain |d - d0| + |v_robot|, so a following fish 2 cm
    inside its equilibrium distance of a resting replica kicks at 2 cm/s (it does not sit still)."""
    cfg, f = _following_fish(0.75)
    d0 = max(cfg.guppy.follow_distance_cm, f.zone_radius_cm)
    # 12 cm/s kick pulled down towards follow_gain * 2 + 0 (0.736 cm/s) by 0.75: 12 - 0.75 * (12 - 0.736)
    _, v0 = f.replica.attraction_to_replica(0.0, 12.0, d0 - 2.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    assert v0 == pytest.approx(12.0 - 0.75 * (12.0 - 2.0 * cfg.guppy.follow_gain_per_s))
    cfg1, f1 = _following_fish(1.0)
    _, v1 = f1.replica.attraction_to_replica(0.0, 12.0, d0 - 2.0, 0.0, 0.5, 0.0, 0.0, 0.0)
    assert v1 == pytest.approx(2.0 * cfg1.guppy.follow_gain_per_s)


def test_bout_rates_by_hand():
    """docs/method.md §11: start = follow_start * i^k * (1 + join * max(0, 1 - d / range)),
    end = follow_stop * (1 - i) / max(i, 0.01)^(k - 1)."""
    # k = 1, no joining: the model before (start ~ i, end ~ 1 - i)
    assert bout_start_rate_per_s(0.4, 0.5, 1.0) == pytest.approx(0.2)
    assert bout_end_rate_per_s(0.02, 0.5, 1.0) == pytest.approx(0.01)
    # k = 2: 0.4 * 0.25 = 0.1 and 0.02 * 0.5 / 0.5 = 0.02; at i = 0.1: 0.004 and 0.02 * 0.9 / 0.1 = 0.18
    assert bout_start_rate_per_s(0.4, 0.5, 2.0) == pytest.approx(0.1)
    assert bout_end_rate_per_s(0.02, 0.5, 2.0) == pytest.approx(0.02)
    assert bout_start_rate_per_s(0.4, 0.1, 2.0) == pytest.approx(0.004)
    assert bout_end_rate_per_s(0.02, 0.1, 2.0) == pytest.approx(0.18)
    # interest 0 does not divide by zero: the floor 0.01
    assert bout_end_rate_per_s(0.02, 0.0, 2.0) == pytest.approx(0.02 / 0.01)
    # joining: the replica 3 cm away within a 12 cm range, gain 4: x (1 + 4 * 0.75) = x 4
    assert bout_start_rate_per_s(0.4, 0.5, 1.0, 4.0, 12.0, 3.0) == pytest.approx(0.8)
    assert bout_start_rate_per_s(0.4, 0.5, 1.0, 4.0, 12.0, 20.0) == pytest.approx(0.2)


def test_a_frightened_fish_swims_less_outside_a_bout():
    """docs/guppy-model.md: outside a following bout the kick speed is x (1 - wariness_slowing * w)."""
    cfg = TanksideConfig(guppy={**TanksideConfig().guppy.model_dump(), "wariness_slowing": 0.6})
    traits = [draw_traits(cfg.guppy, np.random.default_rng(5), boldness=0.5)]
    w = SimulatedWorld(cfg, np.random.default_rng(5), n_fish=1, with_robot=False, fish_in_box=False, traits=traits)
    f = w.fish[0]
    f.free_since_s = 0.0
    f.wariness = 0.5
    f.following = False
    _, v0 = f.replica.respond_to_replica(0.0, 10.0, 80.0, 80.0, 0.0, 0.0, 0.0, f.t_s)  # replica out of range
    assert v0 == pytest.approx(10.0 * (1.0 - 0.6 * 0.5))


def _zone_escapes(zone_speed_cm_s: float, robot_speed_cm_s: float, seed: int = 3, steps: int = 5000) -> int:
    """Escapes of a fish held 4 cm from the robot (inside its personal zone) while the robot comes straight
    at it at ``robot_speed_cm_s``, for 200 s: slower than every fish's tolerance, so only the zone term acts."""
    cfg = TanksideConfig(guppy={**TanksideConfig().guppy.model_dump(), "zone_escape_speed_cm_s": zone_speed_cm_s,
                                "tolerance_shy_cm_s": 20.0, "tolerance_bold_cm_s": 20.0,
                                "wariness_sensitisation": 0.0})  # the same hazard after every escape
    traits = [draw_traits(cfg.guppy, np.random.default_rng(seed), boldness=0.5)]
    w = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=False, fish_in_box=False, traits=traits)
    f = w.fish[0]
    for _ in range(steps):
        f.x_cm, f.y_cm, f.speed_cm_s, f.kick_left = 4.0, 0.0, 0.0, 100.0  # held in place, no kick
        f.zone_factor = 1.0
        f.step(True, 0.0, 0.0, robot_speed_cm_s, 0.0, 0.0)
    return f.escapes


def test_a_replica_creeping_into_the_zone_frightens_less_than_one_driving_in():
    """docs/guppy-model.md: inside the personal zone the hazard is zone_rate * directness * min(1, u / zone_speed)."""
    rate = TanksideConfig().guppy.zone_escape_rate_per_s
    ungraded = _zone_escapes(0.0, 1.0)
    graded = _zone_escapes(10.0, 1.0)  # 1 cm/s of 10: a tenth of the hazard
    fast = _zone_escapes(10.0, 12.0)  # above the zone speed: the full hazard again
    # 200 s at the full hazard, with the refractory time after each escape: tens of escapes
    expected = 200.0 / (1.0 / rate + TanksideConfig().guppy.escape_refractory_s)
    assert 0.7 * expected < ungraded < 1.3 * expected
    assert 0.7 * expected < fast < 1.3 * expected
    assert graded < 0.25 * ungraded
    assert graded >= 1  # a tenth of the hazard, not none


def test_no_following_bout_starts_soon_after_an_escape():
    """docs/guppy-model.md: within follow_pause_after_escape_s of its last escape a fish does not begin to
    follow, however close the replica and however high the start rate; after it, it does."""
    cfg = TanksideConfig(guppy={**TanksideConfig().guppy.model_dump(), "follow_pause_after_escape_s": 20.0})
    traits = [draw_traits(cfg.guppy, np.random.default_rng(7), boldness=0.5)]
    w = SimulatedWorld(cfg, np.random.default_rng(7), n_fish=1, with_robot=False, fish_in_box=False, traits=traits)
    f = w.fish[0]
    f.free_since_s = f.t_s
    escaped_at = f.t_s - 5.0  # 5 s ago
    f.flee_until = escaped_at + cfg.guppy.flee_duration_s
    for _ in range(200):  # a start rate of 0.8 x interest x 7 per s over 10 s a try: certain without the pause
        f.replica.start_or_end_bout(2.0, 0.9, 10.0, f.t_s)
    assert not f.following and f.follow_bouts == 0
    f.replica.start_or_end_bout(2.0, 0.9, 10.0, escaped_at + 20.0)  # the pause is over
    assert f.following and f.follow_bouts == 1


def _lone_fish_beside_a_still_replica(freeze: float, seconds: float = 60.0, seed: int = 11) -> tuple[float, int]:
    """A fish that never pauses of its own accord (rest chance 0), free in the tank, not following, with the
    replica held still 4 cm away (inside its keep-away distance, so keeping away pushes it to swim; a still
    replica draws no escape): (share of the steps it rests, freezes begun)."""
    cfg = TanksideConfig(guppy={**TanksideConfig().guppy.model_dump(), "freeze_chance_per_kick": freeze,
                                "follow_start_rate_per_s": 0.0, "interest_mean": 0.1, "rest_mean_s": 5.0,
                                "idle_pause_length_factor": 1.5})
    traits = [draw_traits(cfg.guppy, np.random.default_rng(seed), boldness=0.5)]
    w = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=False, fish_in_box=False, traits=traits)
    f = w.fish[0]
    f.free_since_s = f.t_s
    f.set_params(f.p._replace(rest_p=0.0))
    resting, freezes, was = 0, 0, False
    steps = int(seconds / cfg.dt_s)
    for _ in range(steps):
        f.step(True, f.x_cm + 4.0, f.y_cm, 0.0, 0.0, 0.0)
        resting += f.resting
        freezes += f.resting and f.frozen and not was
        was = f.resting
        assert not f.following
    return resting / steps, freezes


def test_a_lone_fish_freezes_beside_the_replica_and_keeping_away_does_not_wake_it():
    """docs/guppy-model.md: outside a bout, at each kick a chance freeze_chance_per_kick to freeze, whatever
    the fish's own pauses, as long as an idle pause on average; keeping away does not end a freeze, and no
    refractory time follows it. With the chance 0 the fish (rest chance 0) never stops."""
    share, freezes = _lone_fish_beside_a_still_replica(0.0)
    assert share == 0.0 and freezes == 0
    share, freezes = _lone_fish_beside_a_still_replica(1.0)
    # a freeze at every kick: resting all the time but for the kick at which one freeze ends (about 1 step
    # in 15 at a kick every 0.5 s and freezes of 5 * 1.5 s); many freezes, back to back
    assert share > 0.9
    mean_s = 5.0 * 1.5
    assert 0.4 * 60.0 / mean_s < freezes < 2.5 * 60.0 / mean_s
    share, freezes = _lone_fish_beside_a_still_replica(0.1)
    assert 0.3 < share < 0.98 and freezes >= 2
