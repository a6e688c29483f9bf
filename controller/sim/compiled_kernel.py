"""The compiled trial of controller.sim.compiled_trial (numba, nopython): see that module.

Each function mirrors the Python code it names (module: function), with the same floating-point operations
in the same order and the same random draws, so that a seed gives the same trial. Imported only when the
fast path runs (numba compiles at the first call; the result is cached on disk).

One file on purpose, although it is long: numba's on-disk cache of a function is renewed only when the
file that defines it changes, not when a function or a constant it uses from another file does, so the
kernel, everything it calls and the parameter names it indexes with must live in this one file.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from controller.sim import guppy_formulas

# ---------------------------------------------------------------------------------------------- parameters
# the guppy's parameters and derived constants, by the SimulatedGuppy attribute they come from
GUPPY_PARAMS = (
    "_decay", "_tau_min", "_tau_mean", "_v_kick", "_v_kick_sd", "_rest_p", "_rest_mean", "_v_rest",
    "_v_rest_sd", "_turn_steps", "_jitter", "_wob_a", "_wob_rest", "_wob_speed", "_wob_vmax",
    "_hw", "_hh", "_lim_x", "_lim_y", "_gw", "_lw", "_ew", "_gr", "_alpha", "_deflect", "_thig_g", "_thig_r",
    "_rest_refractory", "core_radius_cm", "core_half_cm", "_rep_range", "_rep_gamma",
    "_interest0", "_hab", "_floor", "_replica_range", "_grep", "_garep", "_follow_d", "_follow_gain",
    "_follow_vmax", "_follow_match", "_follow_start", "_follow_stop", "_idle_gain", "_keep_away", "_keep_gain",
    "_keep_speed", "_w_slowing", "_follow_power", "_join_gain", "_join_range", "_follow_pause", "_idle_pause", "_idle_rest_mean", "_freeze",
    "_u_power", "_u_gain", "_u_range", "_u_decay",
    "_zone_r", "_z0", "_zmin", "_zmax", "_intrusion", "_grow", "_shrink", "_tol", "_threat_range",
    "_speed_scale", "_dpow", "_esc_rate", "_zone_rate", "_zone_speed", "_v_esc", "_esc_sd", "_esc_steps", "_refractory",
    "_flee_s", "_flee_speed", "_w_gain", "_w_decay", "_w_sens",
    "_bcx", "_bcy", "_bsx", "_bsy", "_leg", "_door_half", "_door_x", "_door_y", "_door_open_half",
    "_box_clear_cm", "_exit_x", "_exit_y", "_emerge_rate", "_emerge_pull", "_emerge_range", "_lid_urge",
    "_patience", "_door_steer", "dt_s",
)
GUPPY_STATE = (
    "x_cm", "y_cm", "heading_rad", "wobble_rad", "body_heading_rad", "speed_cm_s", "t_s", "resting",
    "_rest_until", "_active_until", "_turn_left", "_turn_per_step", "_kick_left", "_last_kick_t",
    "zone_factor", "wariness", "_refr_left", "_flee_until", "following", "in_box", "free_since_s",
    "_exiting_until", "frozen", "unease",
)
ROBOT_PARAMS = (
    "dt_s", "_L", "_top_wheel", "_cap_max", "_lim_x", "_lim_y", "_body_x", "_body_y", "_accel_step",
    "_decel_step", "_two_decel", "_lag_s", "_arrive", "_rotate_first", "_max_turn", "_motor_alpha",
)
ROBOT_STATE = ("x_cm", "y_cm", "heading_rad", "speed_cm_s", "v_left_cm_s", "v_right_cm_s", "speed_ref_cm_s")
PID_FIELDS = ("kp", "ki", "kd", "i_limit", "integral", "prev_error", "_fresh")
# the behaviour, the scores and the timeline: values computed in compiled_inputs()
BEHAVIOUR_PARAMS = (
    "lx", "ly", "mill_cx", "mill_cy", "mill_r", "mill_ahead", "mill_cap", "target_d", "max_turn", "v_max",
    "speed_base", "speed_norm", "comfort", "too_close", "lead_after", "wait_within", "lose_after", "lead_cap",
    "burst_cm", "burst_done_cm", "care_initial", "care_eta", "care_base", "care_printed", "care_sign",
    "fixed_value", "trial_duration_s",
    "sc_lo", "sc_hi", "sc_zone", "sc_beta_e", "sc_scale_e", "sc_beta_o", "sc_scale_o", "sc_decay_o", "sc_e0",
    "sc_o0",
    "acclimatisation_s", "lid_after_s", "box_after_s", "max_emergence_s", "reaction_s", "body_length_cm",
    "tank_bcx", "tank_bcy", "tank_sx", "tank_sy", "tank_leg", "robot_core_r", "robot_core_half", "max_push_cm",
)


# record codes (controller.record.Stage / Phase)
ST_ACCLIM, ST_EMERGENCE, ST_TRIAL, ST_ENDED = 0, 1, 2, 3
PH_MILLING, PH_APPROACH, PH_LEAD, PH_STOPPED = 0, 1, 2, 3
END_COMPLETED, END_STOPPED = 1, 2


_PI = math.pi
_TWO_PI = 2.0 * math.pi
_SQRT_HALF = math.sqrt(0.5)
_SQRT_TWO = math.sqrt(2.0)

# parameter and state indices as module constants (numba freezes them at compile time)
for _prefix, _names in (("G", GUPPY_PARAMS), ("GS", GUPPY_STATE), ("R", ROBOT_PARAMS), ("RS", ROBOT_STATE),
                        ("B", BEHAVIOUR_PARAMS)):
    for _i, _n in enumerate(_names):
        globals()[f"{_prefix}_{_n.lstrip('_')}"] = _i


# ------------------------------------------------------------------------------------- random draws
@njit(cache=True)
def _normal(rng, buf, idx):
    """controller.sim.draws.Draws.normal: the next of a block of rng.standard_normal(block)."""
    i = idx[0]
    if i >= buf.size:
        buf[:] = rng.standard_normal(buf.size)
        i = 0
    idx[0] = i + 1
    return buf[i]


@njit(cache=True)
def _uniform(rng, buf, idx):
    """Draws.uniform: the next of a block of 1 - rng.random(block), in (0, 1]."""
    i = idx[1]
    if i >= buf.size:
        buf[:] = 1.0 - rng.random(buf.size)
        i = 0
    idx[1] = i + 1
    return buf[i]


# ------------------------------------------------------------------------------------- formulas
@njit(cache=True)
def _dl_mul(x, y):
    """Veltkamp-Dekker product as CPython's math.hypot does it (Modules/mathmodule.c: dl_mul)."""
    t = x * 134217729.0
    xh = t - (t - x)
    xl = x - xh
    t = y * 134217729.0
    yh = t - (t - y)
    yl = y - yh
    p = xh * yh
    q = xh * yl + xl * yh
    z = p + q
    return z, p - z + q + xl * yl


@njit(cache=True)
def _hypot(a, b):
    """CPython's math.hypot(a, b) (vector_norm: scaling, compensated sum, corrected square root), which
    libm's hypot differs from in the last bit now and then; the robot's step uses it."""
    a = abs(a)
    b = abs(b)
    mx = a if a > b else b
    if math.isinf(mx):
        return mx
    if a != a or b != b:
        return math.nan
    if mx == 0.0:
        return mx
    _, e = math.frexp(mx)
    scale = math.ldexp(1.0, -e)
    csum = 1.0
    frac1 = 0.0
    frac2 = 0.0
    for x in (a, b):
        x *= scale
        hi, lo = _dl_mul(x, x)
        s = csum + hi
        frac2 += hi - (s - csum)
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _dl_mul(-h, h)
    s = csum + hi
    frac2 += hi - (s - csum)
    csum = s
    frac1 += lo
    x = csum - 1.0 + (frac1 + frac2)
    h += x / (2.0 * h)
    return h / scale


# the unease's, the calm's and the bouts' formulas compiled from controller.sim.guppy_formulas itself
# (plain floats and math): one definition for both engines
_unsettling_rate = njit(cache=True)(guppy_formulas.unsettling_rate_per_s)
_unease_after = njit(cache=True)(guppy_formulas.unease_after)
_calm = njit(cache=True)(guppy_formulas.calm)
_bout_start_rate = njit(cache=True)(guppy_formulas.bout_start_rate_per_s)
_bout_end_rate = njit(cache=True)(guppy_formulas.bout_end_rate_per_s)


@njit(cache=True)
def _wrap(a):
    return (a + _PI) % _TWO_PI - _PI


@njit(cache=True)
def _kick_duration(tau_min, tau_mean, u1, u2):
    return tau_min - 0.5 * (tau_mean - tau_min) * math.log(u1 * u2)


@njit(cache=True)
def _wall_turn(gamma, length, eps, r, theta):
    q = r / length
    return gamma * math.exp(-q * q) * math.sin(theta) * (1.0 + eps * math.cos(2.0 * theta))


@njit(cache=True)
def _attraction(gamma, d0, length, d, psi):
    q = d / length
    return gamma * (d - d0) / d0 / (1.0 + q * q) * math.sin(psi)


@njit(cache=True)
def _alignment(gamma, length, d, dphi):
    q = d / length
    return gamma * math.exp(-q * q) * math.sin(dphi)


@njit(cache=True)
def _repulsion(gamma, rng_cm, d, psi):
    if d >= rng_cm:
        return 0.0
    return -gamma * (1.0 - d / rng_cm) * math.sin(psi)


@njit(cache=True)
def _escape_hazard(rate, zone_rate, closeness, u, tol, scale, directness, power, zone_ratio, in_zone, sens,
                   wariness, zone_speed):
    if directness <= 0.0:
        return 0.0
    excess = u - tol
    h = 0.0
    if excess > 0.0:
        h = rate * closeness * closeness * excess / scale * directness ** power * zone_ratio
    if in_zone:
        pace = 1.0
        if zone_speed > 0.0 and u < zone_speed:
            pace = u / zone_speed
        h += zone_rate * directness * pace
    return h * (1.0 + sens * wariness)


@njit(cache=True)
def _axis_gap(ax, ay, aux, auy, ah, bx, by, bux, buy, bh):
    """controller.sim.hard_core.axis_gap_cm."""
    rx = ax - bx
    ry = ay - by
    c = aux * bux + auy * buy
    d1 = aux * rx + auy * ry
    e1 = bux * rx + buy * ry
    den = 1.0 - c * c
    s = (c * e1 - d1) / den if den > 1e-9 else 0.0
    s = ah if s > ah else (-ah if s < -ah else s)
    t = e1 + s * c
    if t > bh or t < -bh:
        t = bh if t > bh else -bh
        s = t * c - d1
        s = ah if s > ah else (-ah if s < -ah else s)
    gx = rx + s * aux - t * bux
    gy = ry + s * auy - t * buy
    g = math.sqrt(gx * gx + gy * gy)
    if g < 1e-9:
        r = math.sqrt(rx * rx + ry * ry)
        if r > 1e-9:
            return 0.0, rx / r, ry / r
        return 0.0, -auy, aux
    return g, gx / g, gy / g


# ------------------------------------------------------------------------------------- the guppy
@njit(cache=True)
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


@njit(cache=True)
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
        turn += _wall_turn(gw, lw, ew, r, _wrap(h))
    r = hw + x
    if r < rmin:
        rmin = r
    if r < reach:
        turn += _wall_turn(gw, lw, ew, r, _wrap(h - _PI))
    r = hh - y
    if r < rmin:
        rmin = r
    if r < reach:
        turn += _wall_turn(gw, lw, ew, r, _wrap(h - 0.5 * _PI))
    r = hh + y
    if r < rmin:
        rmin = r
    if r < reach:
        turn += _wall_turn(gw, lw, ew, r, _wrap(h + 0.5 * _PI))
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
            turn += _wall_turn(gw, lw, ew, r, _wrap(h - wdir))
            if r < rmin:
                rmin = r
    return turn, rmin


@njit(cache=True)
def _escape(gp, gs, dx, dy, rng, nbuf, ubuf, idx, box_present, door_open):
    """avoidance.Avoidance._escape."""
    away = math.atan2(dy, dx) + gp[G_esc_sd] * _normal(rng, nbuf, idx)
    turn = _wrap(away - gs[GS_heading_rad]) + _wall_sum(gp, gs, gs[GS_x_cm], gs[GS_y_cm], away, box_present,
                                                        door_open)[0]
    steps = gp[G_esc_steps]
    gs[GS_turn_left] = steps
    gs[GS_turn_per_step] = turn / steps
    gs[GS_speed_cm_s] = gp[G_v_esc] * math.exp(0.2 * _normal(rng, nbuf, idx))
    u1 = _uniform(rng, ubuf, idx)
    u2 = _uniform(rng, ubuf, idx)
    gs[GS_kick_left] = _kick_duration(gp[G_tau_min], gp[G_tau_mean], u1, u2)
    gs[GS_refr_left] = gp[G_refractory]
    gs[GS_flee_until] = gs[GS_t_s] + gp[G_flee_s]
    gs[GS_wariness] += gp[G_w_gain] * (1.0 - gs[GS_wariness])
    gs[GS_resting] = 0.0
    gs[GS_following] = 0.0


@njit(cache=True)
def _sense_the_robot(gp, gs, rx, ry, rvx, rvy, rng, nbuf, ubuf, idx, box_present, door_open):
    """avoidance.Avoidance._sense_the_robot (with _adapt_personal_zone)."""
    dx = gs[GS_x_cm] - rx
    dy = gs[GS_y_cm] - ry
    dist = math.sqrt(dx * dx + dy * dy) + 1e-9
    u = (rvx * dx + rvy * dy) / dist
    z = gs[GS_zone_factor]
    in_zone = dist < gp[G_zone_r] * z
    if in_zone and u > gp[G_intrusion]:
        z *= gp[G_grow]
        if z > gp[G_zmax]:
            z = gp[G_zmax]
    else:
        z *= gp[G_shrink]
        if z < gp[G_zmin]:
            z = gp[G_zmin]
    gs[GS_zone_factor] = z
    if gp[G_u_gain] > 0.0 and gs[GS_following] == 0.0:
        r = _unsettling_rate(gp[G_u_gain], u, gp[G_tol], gp[G_speed_scale], dist, gp[G_u_range])
        if r > 0.0:
            gs[GS_unease] = _unease_after(gs[GS_unease], r, gp[G_dt_s])
    if gs[GS_refr_left] > 0.0:
        gs[GS_refr_left] -= gp[G_dt_s]
    elif dist < gp[G_threat_range]:
        if u > 0.0:
            directness = u / (math.sqrt(rvx * rvx + rvy * rvy) + 1e-9)
            hz = _escape_hazard(gp[G_esc_rate], gp[G_zone_rate], 1.0 - dist / gp[G_threat_range], u, gp[G_tol],
                                gp[G_speed_scale], directness, gp[G_dpow], gs[GS_zone_factor] / gp[G_z0], in_zone,
                                gp[G_w_sens], gs[GS_wariness], gp[G_zone_speed])
            if hz > 0.0 and _uniform(rng, ubuf, idx) < hz * gp[G_dt_s]:
                _escape(gp, gs, dx, dy, rng, nbuf, ubuf, idx, box_present, door_open)


@njit(cache=True)
def _interest_now(gp, gs):
    """replica_following.ReplicaFollowing.interest_now (free_since_s < 0: still in the box, None)."""
    if gs[GS_free_since_s] < 0.0:
        return 0.0
    floor = gp[G_floor]
    fade = floor + (1.0 - floor) * math.exp(-(gs[GS_t_s] - gs[GS_free_since_s]) / gp[G_hab])
    return gp[G_interest0] * fade * _calm_now(gp, gs)


@njit(cache=True)
def _calm_now(gp, gs):
    """replica_following.ReplicaFollowing.calm_now."""
    return _calm(gs[GS_wariness], gs[GS_unease], gp[G_u_power])


@njit(cache=True)
def _respond_to_replica(gp, gs, turn, v0, rx, ry, rvx, rvy, r_heading, t, rng, ubuf, idx):
    """replica_following: _respond_to_replica, _start_or_end_bout, _attraction_to_replica."""
    interest = _interest_now(gp, gs)
    h = gs[GS_heading_rad]
    ox = rx - gs[GS_x_cm]
    oy = ry - gs[GS_y_cm]
    dd = math.sqrt(ox * ox + oy * oy) + 1e-9
    elapsed = t - gs[GS_last_kick_t]
    rr = gp[G_replica_range]
    k = gp[G_follow_power]
    if gs[GS_following] != 0.0:
        if dd > rr or _uniform(rng, ubuf, idx) < _bout_end_rate(gp[G_follow_stop], interest, k) * elapsed:
            gs[GS_following] = 0.0
    elif (dd < rr and t - (gs[GS_flee_until] - gp[G_flee_s]) >= gp[G_follow_pause]
          and _uniform(rng, ubuf, idx) < _bout_start_rate(gp[G_follow_start], interest, k, gp[G_join_gain],
                                                          gp[G_join_range], dd) * elapsed):
        gs[GS_following] = 1.0
    if gs[GS_following] == 0.0:
        v0 *= 1.0 - gp[G_w_slowing] * gs[GS_wariness]
    if dd < gp[G_rep_range]:
        turn += _repulsion(gp[G_rep_gamma], gp[G_rep_range], dd, math.atan2(oy, ox) - h)
    if dd < rr:
        psi = math.atan2(oy, ox) - h
        zone = gp[G_zone_r] * gs[GS_zone_factor]
        rv2 = rvx * rvx + rvy * rvy
        following = gs[GS_following] != 0.0
        if following:
            gain = 1.0
            d0 = gp[G_follow_d] if gp[G_follow_d] > zone else zone
        else:
            d0 = gp[G_follow_d] + gp[G_keep_away] * (1.0 - interest)
            if zone > d0:
                d0 = zone
            if dd < d0:
                gain = gp[G_keep_gain] * (1.0 - interest)
                keep = gp[G_keep_speed] * (1.0 - interest)
                if keep > v0 and not (gs[GS_resting] != 0.0 and gs[GS_frozen] != 0.0):
                    v0 = keep
                    gs[GS_resting] = 0.0
            else:
                gain = gp[G_idle_gain] * interest
        turn += gain * _attraction(gp[G_grep], d0, rr, dd, psi)
        if rv2 > 1.0:
            turn += gain * _alignment(gp[G_garep], rr, dd, r_heading - h)
        if following:
            catch = gp[G_follow_gain] * abs(dd - d0) + math.sqrt(rv2)
            if catch > gp[G_follow_vmax]:
                catch = gp[G_follow_vmax]
            if dd > d0 and math.cos(psi) > 0.0 and catch > v0:
                v0 = catch
                gs[GS_resting] = 0.0
            elif catch < v0:
                v0 -= gp[G_follow_match] * (v0 - (catch if catch > 0.0 else 0.0))
    return turn, v0


@njit(cache=True)
def _exit_hazard(gp, gs, rx, ry, box_present, door_open, lid_present):
    """start_box.StartBoxSides.exit_hazard_per_s (with a robot)."""
    if not (box_present and door_open and gs[GS_in_box] != 0.0):
        return 0.0
    rate = gp[G_emerge_rate] * (1.0 if lid_present else gp[G_lid_urge])
    ddx = rx - gp[G_door_x]
    ddy = ry - gp[G_door_y]
    er = gp[G_emerge_range]
    near = math.exp(-(ddx * ddx + ddy * ddy) / (er * er))
    rate *= 1.0 + gp[G_emerge_pull] * gp[G_interest0] * near
    return rate


@njit(cache=True)
def _kick(gp, gs, rx, ry, rvx, rvy, r_heading, rng, nbuf, ubuf, idx, box_present, door_open, lid_present):
    """guppy.SimulatedGuppy._kick for a fish alone with the robot."""
    t = gs[GS_t_s]
    u1 = _uniform(rng, ubuf, idx)
    u2 = _uniform(rng, ubuf, idx)
    gs[GS_kick_left] = _kick_duration(gp[G_tau_min], gp[G_tau_mean], u1, u2)
    # _pause_or_resume
    idle = gs[GS_free_since_s] >= 0.0 and gs[GS_following] == 0.0  # free, not following
    if gs[GS_resting] != 0.0:
        if t >= gs[GS_rest_until]:
            gs[GS_resting] = 0.0
            gs[GS_active_until] = t if gs[GS_frozen] != 0.0 else t + gp[G_rest_refractory]
    elif idle and gp[G_freeze] > 0.0 and _uniform(rng, ubuf, idx) < gp[G_freeze]:
        gs[GS_resting] = 1.0
        gs[GS_frozen] = 1.0
        gs[GS_rest_until] = t - gp[G_idle_rest_mean] * math.log(_uniform(rng, ubuf, idx))
    elif t >= gs[GS_active_until]:
        p_rest = gp[G_rest_p]
        mean_s = gp[G_idle_rest_mean] if idle else gp[G_rest_mean]
        if idle:
            p_rest *= gp[G_idle_pause]
        if _uniform(rng, ubuf, idx) < p_rest:
            gs[GS_resting] = 1.0
            gs[GS_frozen] = 0.0
            gs[GS_rest_until] = t - mean_s * math.log(_uniform(rng, ubuf, idx))
    # _wall_noise_and_speed
    wall, rmin = _wall_sum(gp, gs, gs[GS_x_cm], gs[GS_y_cm], gs[GS_heading_rad], box_present, door_open)
    q = rmin / gp[G_lw]
    turn = wall + gp[G_gr] * (1.0 - gp[G_alpha] * math.exp(-q * q)) * _normal(rng, nbuf, idx)
    if gs[GS_resting] != 0.0:
        v0 = gp[G_v_rest] * math.exp(gp[G_v_rest_sd] * _normal(rng, nbuf, idx))
    else:
        v0 = gp[G_v_kick] * math.exp(gp[G_v_kick_sd] * _normal(rng, nbuf, idx))
    inside = gs[GS_in_box] != 0.0 and box_present
    if t < gs[GS_flee_until]:  # _flee
        away = math.atan2(gs[GS_y_cm] - ry, gs[GS_x_cm] - rx)
        turn = 0.5 * turn + 0.5 * _wrap(away - gs[GS_heading_rad])
        vf = gp[G_flee_speed] * math.exp(gp[G_v_kick_sd] * _normal(rng, nbuf, idx))
        if vf > v0:
            v0 = vf
    if not inside:
        turn, v0 = _respond_to_replica(gp, gs, turn, v0, rx, ry, rvx, rvy, r_heading, t, rng, ubuf, idx)
    if inside and door_open:  # _leave_the_box
        if t < gs[GS_exiting_until]:
            bearing = math.atan2(gp[G_exit_y] - gs[GS_y_cm], gp[G_exit_x] - gs[GS_x_cm])
            steer = gp[G_door_steer]
            turn = (1.0 - steer) * turn + steer * _wrap(bearing - gs[GS_heading_rad])
            if v0 < gp[G_v_kick]:
                v0 = gp[G_v_kick]
            gs[GS_resting] = 0.0
        elif (_uniform(rng, ubuf, idx)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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
    g, ex, ey = _axis_gap(gs[GS_x_cm], gs[GS_y_cm], math.cos(ha), math.sin(ha), gp[G_core_half_cm],
                          rx, ry, math.cos(rh), math.sin(rh), rhl)
    overlap = gp[G_core_radius_cm] + rr - g
    if overlap > 0.0:
        if overlap > max_push:
            overlap = max_push
        _nudge(gp, gs, overlap * ex, overlap * ey, box_present, door_open)
        return 1
    return 0


# ------------------------------------------------------------------------------------- the robot
@njit(cache=True)
def _pid_update(pid, error, dt):
    """robot.pid.PID.update; pid = [kp, ki, kd, i_limit, integral, prev_error, fresh]."""
    integral = pid[4] + error * dt
    lim = pid[3]
    if integral > lim:
        integral = lim
    elif integral < -lim:
        integral = -lim
    pid[4] = integral
    deriv = 0.0 if pid[6] != 0.0 else (error - pid[5]) / dt
    pid[6] = 0.0
    pid[5] = error
    return pid[0] * error + pid[1] * integral + pid[2] * deriv


@njit(cache=True)
def _pid_reset(pid):
    pid[4] = 0.0
    pid[5] = 0.0
    pid[6] = 1.0


@njit(cache=True)
def _robot_step(rp, rs, hpid, spid, has_target, tx, ty, cap):
    """robot.simulated.SimulatedRobot.step (with wheel_speeds)."""
    dt = rp[R_dt_s]
    h = rs[RS_heading_rad]
    x = rs[RS_x_cm]
    y = rs[RS_y_cm]
    if not has_target:
        v_goal = 0.0
        omega_goal = 0.0
        _pid_reset(hpid)
    else:
        dx = tx - x
        dy = ty - y
        dist = _hypot(dx, dy)
        if dist < rp[R_arrive]:
            v_goal = 0.0
            omega_goal = 0.0
            _pid_reset(hpid)
        else:
            e = (math.atan2(dy, dx) - h + math.pi) % _TWO_PI - math.pi
            omega_goal = _pid_update(hpid, e, dt)
            mt = rp[R_max_turn]
            if omega_goal > mt:
                omega_goal = mt
            elif omega_goal < -mt:
                omega_goal = -mt
            if e > rp[R_rotate_first] or e < -rp[R_rotate_first]:
                v_goal = 0.0
            else:
                room = dist - rp[R_arrive] - rs[RS_speed_cm_s] * rp[R_lag_s]
                v_stop = math.sqrt(rp[R_two_decel] * room) if room > 0.0 else 0.0
                v_goal = (cap if cap < v_stop else v_stop) * math.cos(e)
    ref = rs[RS_speed_ref_cm_s]
    if v_goal > ref:
        ref = min(v_goal, ref + rp[R_accel_step])
    else:
        ref = max(v_goal, ref - rp[R_decel_step])
    if ref > cap:
        ref = cap
    rs[RS_speed_ref_cm_s] = ref
    if ref > 0.0:
        u = ref + _pid_update(spid, ref - rs[RS_speed_cm_s], dt)
        if u > cap:
            u = cap
        elif u < 0.0:
            u = 0.0
    else:
        u = 0.0
        _pid_reset(spid)
    # wheel_speeds
    L = rp[R_L]
    top = rp[R_top_wheel]
    half_turn = 0.5 * omega_goal * L
    if abs(half_turn) > top:
        half_turn = math.copysign(top, half_turn)
    room = top - abs(half_turn)
    if u > room:
        u = room
    elif u < -room:
        u = -room
    vl_cmd = u - half_turn
    vr_cmd = u + half_turn
    a = rp[R_motor_alpha]
    vl = rs[RS_v_left_cm_s] + (vl_cmd - rs[RS_v_left_cm_s]) * a
    vr = rs[RS_v_right_cm_s] + (vr_cmd - rs[RS_v_right_cm_s]) * a
    v = 0.5 * (vl + vr)
    if v > cap:
        vl -= v - cap
        vr -= v - cap
        v = cap
    omega = (vr - vl) / L
    rs[RS_v_left_cm_s] = vl
    rs[RS_v_right_cm_s] = vr
    rs[RS_speed_cm_s] = v
    hm = h + 0.5 * omega * dt
    x += v * math.cos(hm) * dt
    y += v * math.sin(hm) * dt
    bx = rp[R_body_x]
    by = rp[R_body_y]
    rs[RS_x_cm] = bx if x > bx else (-bx if x < -bx else x)
    rs[RS_y_cm] = by if y > by else (-by if y < -by else y)
    rs[RS_heading_rad] = (h + omega * dt + math.pi) % _TWO_PI - math.pi


# ------------------------------------------------------------------------------------- the behaviour
@njit(cache=True)
def _draw_bin(weights, u):
    """behaviour.carefulness.draw_bin."""
    total = 0.0
    for w in weights:
        total += w
    target = u * total
    acc = 0.0
    last = 0
    for k in range(weights.size):
        w = weights[k]
        if w > 0.0:
            last = k
            acc += w
            if target < acc:
                return k
    return last


@njit(cache=True)
def _first_corner(corners, rx, ry):
    """behaviour.lead.first_corner_index."""
    theta_r = math.atan2(ry, rx)
    best = 0
    best_d = math.inf
    for k in range(corners.shape[0]):
        d = (theta_r - math.atan2(corners[k, 1], corners[k, 0])) % _TWO_PI
        if d <= 1e-12:
            d = _TWO_PI
        if d < best_d:
            best = k
            best_d = d
    return best


@njit(cache=True)
def _any_positive(a):
    for w in a:
        if w > 0.0:
            return True
    return False


@njit(cache=True)
def _clamp(v, lim):
    return min(max(v, -lim), lim)


@njit(cache=True)
def run_trial(mode, gp, gs, rp, rs, hpid, spid, bp, corners, reference, rng, nbuf, ubuf, idx, brng, n_max,
              rx_prev, ry_prev, out_fish, out_robot, out_codes, out_values):
    """The timeline of loop.TrialRun.step (simulated experimenter, one fish, start box) with the behaviour
    of behaviour/machine.py in ``mode`` (0 competent, 1 fixed, 2 random, 3 inverse). Fills, per step, the
    observed fish (x, y, heading) and robot (x, y, heading), the stage and phase codes and the carefulness,
    avoidance and follow scores; returns (steps, end code, trial start step or -1)."""
    dt = gp[G_dt_s]
    lx = bp[B_lx]
    ly = bp[B_ly]
    inv_dt = 1.0 / dt
    # start box and timeline
    box_present = True
    lid_present = True
    door_open = False
    stage = ST_ACCLIM
    due_door = math.inf
    due_lid = math.inf
    due_box = math.inf
    prompted_door = False
    prompted_lid = False
    prompted_box = False
    lid_prompt_t = -1.0
    door_open_t = 0.0
    trial_start_t = -1.0
    trial_start_step = -1
    stop_requested = False
    end_code = 0
    # behaviour
    phase = PH_MILLING
    sign = bp[B_care_sign]
    if mode == 1:
        care = bp[B_fixed_value]
    else:
        care = bp[B_care_initial]
    chi = reference.copy()
    rbin = -1
    rt0 = -1.0
    has_t0 = False
    near_steps = 0
    far_steps = 0
    cap_now = bp[B_mill_cap]
    # scores (metrics.ScoreState)
    avoid = bp[B_sc_e0]
    follow = bp[B_sc_o0]
    primed = False
    sfx = 0.0
    sfy = 0.0
    srx = 0.0
    sry = 0.0
    # lead (LeadState)
    corner_index = 0
    has_burst = False
    burst_x = 0.0
    burst_y = 0.0
    burst_is_corner = False
    # robot command
    has_target = False
    tx = 0.0
    ty = 0.0
    cmd_cap = 0.0
    rr = bp[B_robot_core_r]
    rhl = bp[B_robot_core_half]
    max_push = bp[B_max_push_cm]
    step = 0
    while step < n_max:
        t = step * dt
        # observe
        fx = gs[GS_x_cm]
        fy = gs[GS_y_cm]
        fh = gs[GS_body_heading_rad]
        rx = rs[RS_x_cm]
        ry = rs[RS_y_cm]
        rh = rs[RS_heading_rad]
        if stop_requested:
            stage = ST_ENDED
            end_code = END_STOPPED
        else:
            # _timeline: acknowledgements due (in the order prompted), then the stage's rules
            if due_door <= t:
                due_door = math.inf
                door_open = True
                door_open_t = t
                stage = ST_EMERGENCE
            if due_lid <= t:
                due_lid = math.inf
                lid_present = False
            if due_box <= t:
                due_box = math.inf
                box_present = False
                lid_present = False
                door_open = False
                if gs[GS_in_box] != 0.0:
                    gs[GS_in_box] = 0.0
                    if gs[GS_free_since_s] < 0.0:
                        gs[GS_free_since_s] = gs[GS_t_s]
            if stage == ST_ACCLIM:
                if t >= bp[B_acclimatisation_s] and not prompted_door:
                    prompted_door = True
                    due_door = t + bp[B_reaction_s]
            elif stage == ST_EMERGENCE:
                since_door = t - door_open_t
                if since_door >= bp[B_lid_after_s] and not prompted_lid:
                    lid_prompt_t = t
                    prompted_lid = True
                    due_lid = t + bp[B_reaction_s]
                if lid_prompt_t >= 0.0 and t - lid_prompt_t >= bp[B_box_after_s] and not prompted_box:
                    prompted_box = True
                    due_box = t + bp[B_reaction_s]
                u_ = (fx - bp[B_tank_bcx]) * bp[B_tank_sx]
                v_ = (fy - bp[B_tank_bcy]) * bp[B_tank_sy]
                depth = (bp[B_tank_leg] - u_ - v_) / _SQRT_TWO
                if depth <= -0.5 * bp[B_body_length_cm]:
                    stage = ST_TRIAL
                    trial_start_t = t
                    trial_start_step = step
                    # behaviour.start_trial: scores, policy, approach
                    avoid = bp[B_sc_e0]
                    follow = bp[B_sc_o0]
                    primed = False
                    if mode == 0 or mode == 3:
                        care = bp[B_care_initial]
                    elif mode == 2:
                        chi[:] = reference
                        rbin = -1
                        care = bp[B_care_initial]
                        has_t0 = False
                    far_steps = 0
                    phase = PH_APPROACH
                    near_steps = 0
                    if mode == 2:
                        if not _any_positive(chi):
                            chi[:] = reference
                        rbin = _draw_bin(chi, brng.random())
                        care = (rbin + 0.5) / chi.size
                        rt0 = t
                        has_t0 = True
                    cap_now = bp[B_v_max] * (1.0 - care + bp[B_speed_base]) / bp[B_speed_norm]
                elif since_door >= bp[B_max_emergence_s]:
                    stop_requested = True
            elif stage == ST_TRIAL:
                if t - trial_start_t >= bp[B_trial_duration_s] - 1e-9:
                    stage = ST_ENDED
                    end_code = END_COMPLETED
        # behaviour
        if stage == ST_TRIAL:
            # ScoreState.update
            dxs = fx - rx
            dys = fy - ry
            dist = math.sqrt(dxs * dxs + dys * dys)
            in_zone = dist < bp[B_sc_zone]
            updated = False
            if primed:
                rho_x = srx - sfx
                rho_y = sry - sfy
                norm = math.sqrt(rho_x * rho_x + rho_y * rho_y)
                if norm == 0.0:
                    d = 0.0
                else:
                    d = ((fx - sfx) * rho_x + (fy - sfy) * rho_y) / norm / dt
                lo = bp[B_sc_lo]
                hi = bp[B_sc_hi]
                e = 0.0
                o = 0.0
                if d < 0.0:
                    xx = -d
                    if xx < lo:
                        xx = lo
                    elif xx > hi:
                        xx = hi
                    e = (xx - lo) / (hi - lo)
                elif d > 0.0:
                    xx = d
                    if xx < lo:
                        xx = lo
                    elif xx > hi:
                        xx = hi
                    o = (xx - lo) / (hi - lo)
                i = 1.0 if in_zone else 0.0
                beta = bp[B_sc_beta_e]
                v = beta * i * bp[B_sc_scale_e] * e + (1.0 - beta) * avoid
                if v < 0.0:
                    v = 0.0
                elif v > 1.0:
                    v = 1.0
                avoid = v
                beta = bp[B_sc_beta_o]
                v = beta * i * bp[B_sc_scale_o] * (1.0 + math.exp(-o / bp[B_sc_decay_o])) * o + (1.0 - beta) * follow
                if v < 0.0:
                    v = 0.0
                elif v > 1.0:
                    v = 1.0
                follow = v
                updated = True
            else:
                primed = True
            sfx = fx
            sfy = fy
            srx = rx
            sry = ry
            if updated and (mode == 0 or mode == 3):  # AdaptiveCarefulness.update
                if bp[B_care_printed] != 0.0:
                    a = (1.0 - bp[B_care_eta]) * care + bp[B_care_eta] * (sign * (avoid - bp[B_care_base])) * dt
                else:
                    a = care + bp[B_care_eta] * (sign * (avoid - bp[B_care_base])) * dt
                care = min(max(a, 0.0), 1.0)
            go_lead = False
            go_approach = False
            if phase == PH_APPROACH:
                if dist <= bp[B_comfort]:
                    near_steps += 1
                    near_s = near_steps * dt
                    if near_s > bp[B_lead_after] and dist >= bp[B_too_close]:
                        go_lead = True
                else:
                    near_steps = 0
                if go_lead:  # _enter_lead
                    if mode == 2 and rbin >= 0 and has_t0:
                        chi[rbin] = max(0.0, chi[rbin] - (t - rt0) / bp[B_trial_duration_s])
                        has_t0 = False
                        if not _any_positive(chi):
                            chi[:] = reference
                    phase = PH_LEAD
                    far_steps = 0
                    corner_index = _first_corner(corners, rx, ry)
                    has_burst = False
                    burst_is_corner = False
            else:
                if dist > bp[B_wait_within]:
                    far_steps += 1
                    far_s = far_steps * dt
                    if far_s > bp[B_lose_after]:
                        go_approach = True
                else:
                    far_steps = 0
                if go_approach:  # _enter_approach
                    phase = PH_APPROACH
                    near_steps = 0
                    if mode == 2:
                        if not _any_positive(chi):
                            chi[:] = reference
                        rbin = _draw_bin(chi, brng.random())
                        care = (rbin + 0.5) / chi.size
                        rt0 = t
                        has_t0 = True
                    cap_now = bp[B_v_max] * (1.0 - care + bp[B_speed_base]) / bp[B_speed_norm]
            if phase == PH_APPROACH:  # _approach_decision, approach_target
                hh = fh
                if hh != hh:
                    hh = 0.0
                vx = rx - fx
                vy = ry - fy
                n = math.sqrt(vx * vx + vy * vy)
                ch = math.cos(hh)
                sh = math.sin(hh)
                if n > 0.0:
                    ux = vx / n
                    uy = vy / n
                else:
                    ux = ch
                    uy = sh
                td = bp[B_target_d]
                gx = fx + td * ux
                gy = fy + td * uy
                side = 1.0 if ch * vy - sh * vx > 0.0 else -1.0
                nu = care * bp[B_max_turn] * side
                c = math.cos(nu)
                si = math.sin(nu)
                px = gx - rx
                py = gy - ry
                tgx = rx + c * px - si * py
                tgy = ry + si * px + c * py
                cap_now = bp[B_v_max] * (1.0 - care + bp[B_speed_base]) / bp[B_speed_norm]
            else:  # _lead_decision, LeadState.target
                ready = False
                if has_burst:
                    bdx = burst_x - rx
                    bdy = burst_y - ry
                    if math.sqrt(bdx * bdx + bdy * bdy) > bp[B_burst_done_cm]:
                        ready = True
                    elif burst_is_corner:
                        corner_index = (corner_index + 1) % corners.shape[0]
                        burst_is_corner = False
                if not ready:
                    if dist <= bp[B_wait_within]:
                        cx = corners[corner_index, 0]
                        cy = corners[corner_index, 1]
                        vx = cx - rx
                        vy = cy - ry
                        n = math.sqrt(vx * vx + vy * vy)
                        if n <= bp[B_burst_cm]:
                            bx_ = cx
                            by_ = cy
                            is_corner = True
                        else:
                            k = bp[B_burst_cm] / n
                            bx_ = rx + k * vx
                            by_ = ry + k * vy
                            is_corner = False
                        burst_x = min(max(bx_, -lx), lx)
                        burst_y = min(max(by_, -ly), ly)
                        has_burst = True
                        burst_is_corner = is_corner
                    elif not has_burst:
                        burst_x = min(max(rx, -lx), lx)
                        burst_y = min(max(ry, -ly), ly)
                        has_burst = True
                tgx = burst_x
                tgy = burst_y
                cap_now = bp[B_lead_cap]
            has_target = True
            tx = _clamp(tgx, lx)
            ty = _clamp(tgy, ly)
            cmd_cap = cap_now
        elif stage == ST_ENDED:  # Behaviour.stop
            if phase != PH_STOPPED:
                if phase == PH_APPROACH and mode == 2 and rbin >= 0 and has_t0:
                    chi[rbin] = max(0.0, chi[rbin] - (t - rt0) / bp[B_trial_duration_s])
                    has_t0 = False
                phase = PH_STOPPED
            has_target = False
            cmd_cap = 0.0
        else:  # Behaviour.mill
            phase = PH_MILLING
            theta = math.atan2(ry - bp[B_mill_cy], rx - bp[B_mill_cx]) + bp[B_mill_ahead]
            mx = bp[B_mill_cx] + bp[B_mill_r] * math.cos(theta)
            my = bp[B_mill_cy] + bp[B_mill_r] * math.sin(theta)
            has_target = True
            tx = min(max(mx, -lx), lx)
            ty = min(max(my, -ly), ly)
            cmd_cap = bp[B_mill_cap]
        # world.command -> SimulatedRobot.send
        if has_target:
            rlx = rp[R_lim_x]
            rly = rp[R_lim_y]
            tx = rlx if tx > rlx else (-rlx if tx < -rlx else tx)
            ty = rly if ty > rly else (-rly if ty < -rly else ty)
        cc = cmd_cap
        if not cc > 0.0:
            cc = 0.0
        robot_cap = cc if cc < rp[R_cap_max] else rp[R_cap_max]
        # record
        out_fish[step, 0] = fx
        out_fish[step, 1] = fy
        out_fish[step, 2] = fh
        out_robot[step, 0] = rx
        out_robot[step, 1] = ry
        out_robot[step, 2] = rh
        out_codes[step, 0] = stage
        out_codes[step, 1] = phase
        out_values[step, 0] = care
        out_values[step, 1] = avoid
        out_values[step, 2] = follow
        step += 1
        if stage == ST_ENDED:
            break
        # world.advance
        _robot_step(rp, rs, hpid, spid, has_target, tx, ty, robot_cap)
        nrx = rs[RS_x_cm]
        nry = rs[RS_y_cm]
        nrh = rs[RS_heading_rad]
        rvx = (nrx - rx_prev) * inv_dt
        rvy = (nry - ry_prev) * inv_dt
        rx_prev = nrx
        ry_prev = nry
        _guppy_step(gp, gs, nrx, nry, rvx, rvy, nrh, rng, nbuf, ubuf, idx, box_present, door_open, lid_present)
        for _ in range(2):
            if _push_off_replica(gp, gs, nrx, nry, nrh, rr, rhl, max_push, box_present, door_open) == 0:
                break
    return step, end_code, trial_start_step
