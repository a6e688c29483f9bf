"""The simulated guppy's kick and step in compiled code (docs/method.md §11), for one fish with the robot."""

from __future__ import annotations

import math

from controller.sim.engine.cache import inlined
from controller.sim.draws import next_normal, next_uniform
from controller.sim.engine.fish_robot import _exit_hazard, _respond_to_replica, _sense_the_robot
from controller.sim.engine.fish_walls import _coast, _wall_sum
from controller.sim.guppy import pause_or_resume
from controller.sim.guppy_formulas import kick_duration_s, wrap
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@inlined
def _kick(gp, gs, rx, ry, rvx, rvy, r_heading, rng, nbuf, ubuf, idx, box_present, door_open, lid_present):
    """guppy.SimulatedGuppy._kick for a fish alone with the robot."""
    t = gs[GS_t_s]
    u1 = next_uniform(rng, ubuf, idx)
    u2 = next_uniform(rng, ubuf, idx)
    gs[GS_kick_left] = kick_duration_s(gp[G_tau_min], gp[G_tau_mean], u1, u2)
    # _pause_or_resume
    idle = gs[GS_free_since_s] >= 0.0 and gs[GS_following] == 0.0  # free, not following
    resting, frozen, gs[GS_rest_until], gs[GS_active_until] = pause_or_resume(
        t, idle, gs[GS_resting] != 0.0, gs[GS_frozen] != 0.0, gs[GS_rest_until], gs[GS_active_until], gp[G_rest_p],
        gp[G_rest_refractory], gp[G_freeze], gp[G_idle_rest_mean], gp[G_rest_mean], gp[G_idle_pause], rng, ubuf,
        idx)
    gs[GS_resting] = 1.0 if resting else 0.0
    gs[GS_frozen] = 1.0 if frozen else 0.0
    # _wall_noise_and_speed
    wall, rmin = _wall_sum(gp, gs, gs[GS_x_cm], gs[GS_y_cm], gs[GS_heading_rad], box_present, door_open)
    q = rmin / gp[G_lw]
    turn = wall + gp[G_gr] * (1.0 - gp[G_alpha] * math.exp(-q * q)) * next_normal(rng, nbuf, idx)
    if gs[GS_resting] != 0.0:
        v0 = gp[G_v_rest] * math.exp(gp[G_v_rest_sd] * next_normal(rng, nbuf, idx))
    else:
        v0 = gp[G_v_kick] * math.exp(gp[G_v_kick_sd] * next_normal(rng, nbuf, idx))
    inside = gs[GS_in_box] != 0.0 and box_present
    if t < gs[GS_flee_until]:  # Avoidance.flee
        away = math.atan2(gs[GS_y_cm] - ry, gs[GS_x_cm] - rx)
        turn = 0.5 * turn + 0.5 * wrap(away - gs[GS_heading_rad])
        vf = gp[G_flee_speed] * math.exp(gp[G_v_kick_sd] * next_normal(rng, nbuf, idx))
        if vf > v0:
            v0 = vf
    if not inside:
        turn, v0 = _respond_to_replica(gp, gs, turn, v0, rx, ry, rvx, rvy, r_heading, t, rng, ubuf, idx)
    if inside and door_open:  # StartBoxSides.leave_the_box
        if t < gs[GS_exiting_until]:
            bearing = math.atan2(gp[G_exit_y] - gs[GS_y_cm], gp[G_exit_x] - gs[GS_x_cm])
            steer = gp[G_door_steer]
            turn = (1.0 - steer) * turn + steer * wrap(bearing - gs[GS_heading_rad])
            if v0 < gp[G_v_kick]:
                v0 = gp[G_v_kick]
            gs[GS_resting] = 0.0
        elif (next_uniform(rng, ubuf, idx)
              < _exit_hazard(gp, gs, rx, ry, box_present, door_open, lid_present) * (t - gs[GS_last_kick_t])):
            gs[GS_exiting_until] = t + gp[G_patience]
    gs[GS_last_kick_t] = t
    if turn > _PI:
        turn = _PI
    elif turn < -_PI:
        turn = -_PI
    n = gp[G_turn_steps]
    gs[GS_turn_left] = n
    gs[GS_turn_per_step] = turn / n
    gs[GS_speed_cm_s] = v0


@inlined
def _guppy_step(gp, gs, rx, ry, rvx, rvy, r_heading, rng, nbuf, ubuf, idx, box_present, door_open, lid_present):
    """guppy.SimulatedGuppy.step with a robot."""
    gs[GS_t_s] += gp[G_dt_s]
    if not (gs[GS_in_box] != 0.0 and box_present):
        _sense_the_robot(gp, gs, rx, ry, rvx, rvy, rng, nbuf, ubuf, idx, box_present, door_open)
    if gs[GS_wariness] > 0.0:
        gs[GS_wariness] *= gp[G_w_decay]
    if gs[GS_unease] > 0.0 and gs[GS_free_since_s] >= 0.0:
        gs[GS_unease] *= gp[G_u_decay]
    gs[GS_kick_left] -= gp[G_dt_s]
    if gs[GS_kick_left] <= 0.0:
        _kick(gp, gs, rx, ry, rvx, rvy, r_heading, rng, nbuf, ubuf, idx, box_present, door_open, lid_present)
    _coast(gp, gs, rng, nbuf, idx, box_present, door_open)
