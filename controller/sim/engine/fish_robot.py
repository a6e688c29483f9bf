"""The simulated guppy and the robot in compiled code (docs/method.md §11): avoidance, interest, following
bouts, the exit hazard; the formulas are the rules of controller.sim.guppy_formulas."""

from __future__ import annotations

import math

from controller.sim.engine.cache import inlined
from controller.sim.draws import next_normal, next_uniform
from controller.sim.engine.fish_walls import _wall_sum
from controller.sim.replica_following import bout_change, replica_attraction
from controller.sim.start_box import exit_hazard_per_s
from controller.sim.guppy_formulas import (
    calm,
    escape_hazard_per_s,
    interest,
    kick_duration_s,
    personal_zone_factor,
    repulsion_turn_rad,
    unease_after,
    unsettling_rate_per_s,
    replica_welcome,
    wrap,
)
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@inlined
def _escape(gp, gs, dx, dy, rng, nbuf, ubuf, idx, box_present, door_open):
    """avoidance.Avoidance.escape."""
    away = math.atan2(dy, dx) + gp[G_esc_sd] * next_normal(rng, nbuf, idx)
    turn = wrap(away - gs[GS_heading_rad]) + _wall_sum(gp, gs, gs[GS_x_cm], gs[GS_y_cm], away, box_present,
                                                        door_open)[0]
    steps = gp[G_esc_steps]
    gs[GS_turn_left] = steps
    gs[GS_turn_per_step] = turn / steps
    gs[GS_speed_cm_s] = gp[G_v_esc] * math.exp(0.2 * next_normal(rng, nbuf, idx))
    u1 = next_uniform(rng, ubuf, idx)
    u2 = next_uniform(rng, ubuf, idx)
    gs[GS_kick_left] = kick_duration_s(gp[G_tau_min], gp[G_tau_mean], u1, u2)
    gs[GS_refr_left] = gp[G_refractory]
    gs[GS_flee_until] = gs[GS_t_s] + gp[G_flee_s]
    gs[GS_wariness] += gp[G_w_gain] * (1.0 - gs[GS_wariness])
    gs[GS_resting] = 0.0
    gs[GS_following] = 0.0


@inlined
def _sense_the_robot(gp, gs, rx, ry, rvx, rvy, rng, nbuf, ubuf, idx, box_present, door_open):
    """avoidance.Avoidance.sense_the_robot."""
    dx = gs[GS_x_cm] - rx
    dy = gs[GS_y_cm] - ry
    dist = math.sqrt(dx * dx + dy * dy) + 1e-9
    u = (rvx * dx + rvy * dy) / dist
    z, in_zone = personal_zone_factor(gs[GS_zone_factor], dist, gp[G_zone_r], u, gp[G_intrusion], gp[G_grow],
                                      gp[G_shrink], gp[G_zmin], gp[G_zmax])
    gs[GS_zone_factor] = z
    if gp[G_u_gain] > 0.0 and gs[GS_following] == 0.0:
        r = unsettling_rate_per_s(gp[G_u_gain], u, gp[G_tol], gp[G_speed_scale], dist, gp[G_u_range])
        if r > 0.0:
            gs[GS_unease] = unease_after(gs[GS_unease], r, gp[G_dt_s])
    if gs[GS_refr_left] > 0.0:
        gs[GS_refr_left] -= gp[G_dt_s]
    elif dist < gp[G_threat_range]:
        if u > 0.0:
            directness = u / (math.sqrt(rvx * rvx + rvy * rvy) + 1e-9)
            hz = escape_hazard_per_s(gp[G_esc_rate], gp[G_zone_rate], 1.0 - dist / gp[G_threat_range], u, gp[G_tol],
                                gp[G_speed_scale], directness, gp[G_dpow], gs[GS_zone_factor] / gp[G_z0], in_zone,
                                gp[G_w_sens], gs[GS_wariness], gp[G_zone_speed], gs[GS_following] != 0.0,
                                gp[G_follow_esc])
            if hz > 0.0 and next_uniform(rng, ubuf, idx) < hz * gp[G_dt_s]:
                _escape(gp, gs, dx, dy, rng, nbuf, ubuf, idx, box_present, door_open)


@inlined
def _calm_now(gp, gs):
    """replica_following.ReplicaFollowing.calm_now."""
    return calm(gs[GS_wariness], gs[GS_unease], gp[G_u_power])


@inlined
def _interest_now(gp, gs):
    """replica_following.ReplicaFollowing.interest_now (free_since_s < 0: still in the box, None)."""
    if gs[GS_free_since_s] < 0.0:
        return 0.0
    return interest(gp[G_interest0], gp[G_floor], gp[G_hab], gs[GS_t_s] - gs[GS_free_since_s], _calm_now(gp, gs))


@inlined
def _respond_to_replica(gp, gs, turn, v0, rx, ry, rvx, rvy, r_heading, t, rng, ubuf, idx):
    """replica_following.ReplicaFollowing: respond_to_replica, start_or_end_bout, attraction_to_replica."""
    interest = _interest_now(gp, gs)
    h = gs[GS_heading_rad]
    ox = rx - gs[GS_x_cm]
    oy = ry - gs[GS_y_cm]
    dd = math.sqrt(ox * ox + oy * oy) + 1e-9
    elapsed = t - gs[GS_last_kick_t]
    rr = gp[G_replica_range]
    following, _ = bout_change(gs[GS_following] != 0.0, dd, interest, elapsed, t, rr, gp[G_follow_stop],
                               gp[G_follow_start], gp[G_follow_power], gp[G_join_gain], gp[G_join_range],
                               gs[GS_flee_until] - gp[G_flee_s], gp[G_follow_pause], rng, ubuf, idx)
    gs[GS_following] = 1.0 if following else 0.0
    if gs[GS_following] == 0.0:
        v0 *= 1.0 - gp[G_w_slowing] * gs[GS_wariness]
    if dd < gp[G_rep_range]:
        turn += repulsion_turn_rad(gp[G_rep_gamma], gp[G_rep_range], dd, math.atan2(oy, ox) - h)
    if dd < rr:
        w = replica_welcome(t, gs[GS_flee_until], gs[GS_wariness], gs[GS_unease], gp[G_welcome_power], rvx, rvy,
                            r_heading, ox, oy, dd, gp[G_welcome_speed], gp[G_welcome_crossing])
        turn, v0, wake = replica_attraction(
            turn, v0, dd, math.atan2(oy, ox) - h, interest, rvx, rvy, r_heading, h,
            gp[G_zone_r] * gs[GS_zone_factor], gs[GS_following] != 0.0, gs[GS_resting] != 0.0, gs[GS_frozen] != 0.0,
            gp[G_follow_d], gp[G_keep_away], gp[G_keep_gain], gp[G_keep_speed], gp[G_idle_gain], gp[G_grep],
            gp[G_garep], rr, gp[G_follow_gain], gp[G_follow_vmax], gp[G_follow_match], w,
            gp[G_welcome_gain], gp[G_welcome_kick], gp[G_follow_pace], gp[G_decay], gs[GS_kick_left], gp[G_dt_s])
        if wake:
            gs[GS_resting] = 0.0
    return turn, v0


@inlined
def _exit_hazard(gp, gs, rx, ry, box_present, door_open, lid_present):
    """start_box.StartBoxSides.exit_hazard_per_s (with a robot)."""
    if not (box_present and door_open and gs[GS_in_box] != 0.0):
        return 0.0
    return exit_hazard_per_s(gp[G_emerge_rate], gp[G_lid_urge], gp[G_emerge_pull], gp[G_interest0],
                             gp[G_emerge_range], gp[G_door_x], gp[G_door_y], lid_present, True, rx, ry)
