"""The simulated guppy's walls, start box, coasting and body contacts in compiled code (docs/method.md §11),
for one fish with the robot; the formulas are the rules of controller.sim.guppy_formulas and hard_core."""

from __future__ import annotations

import math

from controller.sim.engine.cache import inlined
from controller.sim.draws import next_normal
from controller.sim.guppy_formulas import slide_along_tank_wall, tank_wall_sum
from controller.sim.hard_core import axis_gap_cm
from controller.sim.start_box import (
    BOX_BLOCKED,
    BOX_THROUGH_DOOR,
    box_clear_cm,
    box_crossing,
    box_wall_term,
    keep_to_own_side,
)
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@inlined
def _box_clear(gp, x, y, in_box, door_open):
    """start_box.StartBoxSides.box_clear."""
    return box_clear_cm(gp[G_bcx], gp[G_bcy], gp[G_bsx], gp[G_bsy], gp[G_leg], gp[G_box_clear_cm],
                        gp[G_door_open_half], gp[G_lim_x], gp[G_lim_y], in_box, door_open, x, y)


@inlined
def _wall_sum(gp, gs, x, y, h, box_present, door_open):
    """guppy.TankWalls.wall_sum (with start_box.StartBoxSides.box_wall_term)."""
    gw = gp[G_gw]
    lw = gp[G_lw]
    ew = gp[G_ew]
    turn, rmin = tank_wall_sum(gp[G_hw], gp[G_hh], gw, lw, ew, gp[G_thig_g], gp[G_thig_r], x, y, h)
    if box_present:
        turn, rmin = box_wall_term(gp[G_bcx], gp[G_bcy], gp[G_bsx], gp[G_bsy], gp[G_leg], gp[G_door_half], gw, lw,
                                   ew, door_open, gs[GS_t_s] < gs[GS_exiting_until], x, y, h, 3.0 * lw, turn, rmin)
    return turn, rmin


@inlined
def _coast(gp, gs, rng, nbuf, idx, box_present, door_open):
    """guppy.SimulatedGuppy._coast (with start_box.StartBoxSides.box_collide)."""
    dt = gp[G_dt_s]
    x = gs[GS_x_cm]
    y = gs[GS_y_cm]
    h = gs[GS_heading_rad]
    if gs[GS_turn_left] > 0:
        h += gs[GS_turn_per_step]
        gs[GS_turn_left] -= 1
    if gp[G_jitter] > 0.0:
        h += gp[G_jitter] * next_normal(rng, nbuf, idx)
    h = (h + _PI) % _TWO_PI - _PI
    v = gs[GS_speed_cm_s] * gp[G_decay]
    gs[GS_speed_cm_s] = v
    vw = v if v < gp[G_wob_vmax] else gp[G_wob_vmax]
    gs[GS_wobble_rad] = (gp[G_wob_a] * gs[GS_wobble_rad]
                         + (gp[G_wob_rest] + gp[G_wob_speed] * vw) * next_normal(rng, nbuf, idx))
    nx = x + v * math.cos(h) * dt
    ny = y + v * math.sin(h) * dt
    lx = gp[G_lim_x]
    ly = gp[G_lim_y]
    if nx > lx or nx < -lx or ny > ly or ny < -ly:
        nx, ny, h = slide_along_tank_wall(lx, ly, gp[G_deflect], nx, ny, h)
    if box_present:
        outcome, nx, ny, h, inside = box_crossing(gp[G_bcx], gp[G_bcy], gp[G_bsx], gp[G_bsy], gp[G_leg],
                                                  gp[G_door_half], lx, ly, door_open, gs[GS_in_box] != 0.0,
                                                  gs[GS_t_s] < gs[GS_exiting_until], x, y, nx, ny, h)
        if outcome == BOX_THROUGH_DOOR:
            gs[GS_in_box] = 1.0 if inside else 0.0
            if not inside and gs[GS_free_since_s] < 0.0:
                gs[GS_free_since_s] = gs[GS_t_s]
        elif outcome == BOX_BLOCKED:
            gs[GS_speed_cm_s] *= 0.5
        nx, ny = _box_clear(gp, nx, ny, gs[GS_in_box] != 0.0, door_open)
    gs[GS_x_cm] = nx
    gs[GS_y_cm] = ny
    gs[GS_heading_rad] = h
    gs[GS_body_heading_rad] = (h + gs[GS_wobble_rad] + _PI) % _TWO_PI - _PI


@inlined
def _nudge(gp, gs, dx, dy, box_present, door_open):
    """guppy.SimulatedGuppy.nudge (with start_box.StartBoxSides.keep_to_own_side)."""
    nx = gs[GS_x_cm] + dx
    ny = gs[GS_y_cm] + dy
    lx = gp[G_lim_x]
    ly = gp[G_lim_y]
    nx = lx if nx > lx else (-lx if nx < -lx else nx)
    ny = ly if ny > ly else (-ly if ny < -ly else ny)
    if box_present:
        in_box = gs[GS_in_box] != 0.0
        ok, nx, ny = keep_to_own_side(gp[G_bcx], gp[G_bcy], gp[G_bsx], gp[G_bsy], gp[G_leg], lx, ly, in_box, nx, ny)
        if not ok:
            return
        nx, ny = _box_clear(gp, nx, ny, in_box, door_open)
    gs[GS_x_cm] = nx
    gs[GS_y_cm] = ny


@inlined
def _push_off_replica(gp, gs, rx, ry, rh, rr, rhl, max_push, box_present, door_open):
    """hard_core._push_fish_off_replica for one fish; returns the number of contacts."""
    if box_present and gs[GS_in_box] != 0.0:
        return 0
    reach = gp[G_core_half_cm] + rhl + gp[G_core_radius_cm] + rr
    dx = gs[GS_x_cm] - rx
    dy = gs[GS_y_cm] - ry
    if dx > reach or dx < -reach or dy > reach or dy < -reach:
        return 0
    ha = gs[GS_body_heading_rad]
    g, ex, ey = axis_gap_cm(gs[GS_x_cm], gs[GS_y_cm], math.cos(ha), math.sin(ha), gp[G_core_half_cm],
                          rx, ry, math.cos(rh), math.sin(rh), rhl)
    overlap = gp[G_core_radius_cm] + rr - g
    if overlap > 0.0:
        if overlap > max_push:
            overlap = max_push
        _nudge(gp, gs, overlap * ex, overlap * ey, box_present, door_open)
        return 1
    return 0
