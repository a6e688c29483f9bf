"""The simulated guppy's walls, start box, coasting and body contacts in compiled code (docs/method.md §11),
for one fish with the robot; the formulas are the rules of controller.sim.guppy_formulas and hard_core."""

from __future__ import annotations

import math

from controller.sim.engine.cache import compiled
from controller.sim.engine.draws import _normal
from controller.sim.guppy_formulas import wall_turn_rad, wrap
from controller.sim.hard_core import axis_gap_cm
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@compiled
def _box_clear(gp, x, y, in_box, door_open):
    """start_box.StartBoxSides._box_clear."""
    sx = gp[G_bsx]
    sy = gp[G_bsy]
    u = (x - gp[G_bcx]) * sx
    v = (y - gp[G_bcy]) * sy
    depth = (gp[G_leg] - u - v) * _SQRT_HALF
    c = gp[G_box_clear_cm]
    if in_box:
        if depth >= c:
            return x, y
        shift = depth - c
    else:
        if depth <= -c:
            return x, y
        shift = depth + c
    if door_open and abs(u - v) * _SQRT_HALF < gp[G_door_open_half]:
        return x, y
    x += shift * sx * _SQRT_HALF
    y += shift * sy * _SQRT_HALF
    lx = gp[G_lim_x]
    ly = gp[G_lim_y]
    x = lx if x > lx else (-lx if x < -lx else x)
    y = ly if y > ly else (-ly if y < -ly else y)
    return x, y


@compiled
def _wall_sum(gp, gs, x, y, h, box_present, door_open):
    """guppy.SimulatedGuppy._wall_sum (with _thigmotaxis_turn and start_box._box_wall_term)."""
    gw = gp[G_gw]
    lw = gp[G_lw]
    ew = gp[G_ew]
    hw = gp[G_hw]
    hh = gp[G_hh]
    reach = 3.0 * lw
    turn = 0.0
    rmin = 1e9
    r = hw - x
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gw, lw, ew, r, wrap(h))
    r = hw + x
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gw, lw, ew, r, wrap(h - _PI))
    r = hh - y
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gw, lw, ew, r, wrap(h - 0.5 * _PI))
    r = hh + y
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gw, lw, ew, r, wrap(h + 0.5 * _PI))
    thig_g = gp[G_thig_g]
    thig_r = gp[G_thig_r]
    if thig_g > 0.0 and rmin > thig_r:
        if rmin == hw - x:
            wd = 0.0
        elif rmin == hw + x:
            wd = _PI
        elif rmin == hh - y:
            wd = 0.5 * _PI
        else:
            wd = -0.5 * _PI
        excess = (rmin - thig_r) / thig_r
        turn += thig_g * (excess if excess < 1.0 else 1.0) * math.sin(wd - h)
    if box_present:
        sx = gp[G_bsx]
        sy = gp[G_bsy]
        u = (x - gp[G_bcx]) * sx
        v = (y - gp[G_bcy]) * sy
        depth = (gp[G_leg] - u - v) * _SQRT_HALF
        r = abs(depth)
        at_door = (door_open and gs[GS_t_s] < gs[GS_exiting_until]
                   and abs(u - v) * _SQRT_HALF < gp[G_door_half] + 1.0)
        if r < reach and not at_door:
            wdir = math.atan2(sy, sx) if depth > 0.0 else math.atan2(-sy, -sx)
            turn += wall_turn_rad(gw, lw, ew, r, wrap(h - wdir))
            if r < rmin:
                rmin = r
    return turn, rmin


@compiled
def _coast(gp, gs, rng, nbuf, idx, box_present, door_open):
    """guppy.SimulatedGuppy._coast (with _slide_along_tank_wall and start_box._box_collide)."""
    dt = gp[G_dt_s]
    x = gs[GS_x_cm]
    y = gs[GS_y_cm]
    h = gs[GS_heading_rad]
    if gs[GS_turn_left] > 0:
        h += gs[GS_turn_per_step]
        gs[GS_turn_left] -= 1
    if gp[G_jitter] > 0.0:
        h += gp[G_jitter] * _normal(rng, nbuf, idx)
    h = (h + _PI) % _TWO_PI - _PI
    v = gs[GS_speed_cm_s] * gp[G_decay]
    gs[GS_speed_cm_s] = v
    vw = v if v < gp[G_wob_vmax] else gp[G_wob_vmax]
    gs[GS_wobble_rad] = (gp[G_wob_a] * gs[GS_wobble_rad]
                         + (gp[G_wob_rest] + gp[G_wob_speed] * vw) * _normal(rng, nbuf, idx))
    nx = x + v * math.cos(h) * dt
    ny = y + v * math.sin(h) * dt
    lx = gp[G_lim_x]
    ly = gp[G_lim_y]
    if nx > lx or nx < -lx or ny > ly or ny < -ly:
        deflect = gp[G_deflect]
        if nx > lx or nx < -lx:
            away = -1.0 if nx > 0.0 else 1.0
            up = math.sin(h) >= 0.0
            nx = lx if nx > lx else -lx
            h = (0.5 * _PI if up else -0.5 * _PI) + (-away if up else away) * deflect
        if ny > ly or ny < -ly:
            away = -1.0 if ny > 0.0 else 1.0
            right = math.cos(h) >= 0.0
            ny = ly if ny > ly else -ly
            h = (0.0 if right else _PI) + (away if right else -away) * deflect
    if box_present:
        # _box_collide
        sx = gp[G_bsx]
        sy = gp[G_bsy]
        leg = gp[G_leg]
        nu = (nx - gp[G_bcx]) * sx
        nv = (ny - gp[G_bcy]) * sy
        new_inside = nu + nv < leg
        in_box = gs[GS_in_box] != 0.0
        if new_inside != in_box:
            u = (x - gp[G_bcx]) * sx
            vv = (y - gp[G_bcy]) * sy
            d_old = leg - u - vv
            d_new = leg - nu - nv
            frac = d_old / (d_old - d_new) if d_old != d_new else 0.0
            along = (u - vv + frac * ((nu - u) - (nv - vv))) * _SQRT_HALF
            if door_open and in_box and gs[GS_t_s] < gs[GS_exiting_until] and abs(along) < gp[G_door_half]:
                gs[GS_in_box] = 1.0 if new_inside else 0.0
                if not new_inside and gs[GS_free_since_s] < 0.0:
                    gs[GS_free_since_s] = gs[GS_t_s]
            else:
                tx = sx * _SQRT_HALF
                ty = -sy * _SQRT_HALF
                if math.cos(h) * tx + math.sin(h) * ty < 0.0:
                    tx = -tx
                    ty = -ty
                if abs(x + tx) > lx or abs(y + ty) > ly:
                    tx = -tx
                    ty = -ty
                gs[GS_speed_cm_s] *= 0.5
                nx = x
                ny = y
                h = math.atan2(ty, tx)
        nx, ny = _box_clear(gp, nx, ny, gs[GS_in_box] != 0.0, door_open)
    gs[GS_x_cm] = nx
    gs[GS_y_cm] = ny
    gs[GS_heading_rad] = h
    gs[GS_body_heading_rad] = (h + gs[GS_wobble_rad] + _PI) % _TWO_PI - _PI


@compiled
def _nudge(gp, gs, dx, dy, box_present, door_open):
    """guppy.SimulatedGuppy.nudge (with start_box._keep_to_own_side)."""
    nx = gs[GS_x_cm] + dx
    ny = gs[GS_y_cm] + dy
    lx = gp[G_lim_x]
    ly = gp[G_lim_y]
    nx = lx if nx > lx else (-lx if nx < -lx else nx)
    ny = ly if ny > ly else (-ly if ny < -ly else ny)
    if box_present:
        in_box = gs[GS_in_box] != 0.0
        sx = gp[G_bsx]
        sy = gp[G_bsy]
        excess = (nx - gp[G_bcx]) * sx + (ny - gp[G_bcy]) * sy - gp[G_leg]
        if (excess < 0.0) != in_box:
            back = excess + (1e-6 if in_box else -1e-6)
            nx -= 0.5 * back * sx
            ny -= 0.5 * back * sy
            nx = lx if nx > lx else (-lx if nx < -lx else nx)
            ny = ly if ny > ly else (-ly if ny < -ly else ny)
            if ((nx - gp[G_bcx]) * sx + (ny - gp[G_bcy]) * sy < gp[G_leg]) != in_box:
                return
        nx, ny = _box_clear(gp, nx, ny, in_box, door_open)
    gs[GS_x_cm] = nx
    gs[GS_y_cm] = ny


@compiled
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
