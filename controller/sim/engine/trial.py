"""The compiled trial: the docs/method.md §2 timeline, the behaviour (§3-§6) and the world's step."""

from __future__ import annotations

import math

from controller.sim.engine.cache import compiled
from controller.behaviour.carefulness import draw_bin
from controller.behaviour.lead import first_corner_index
from controller.robot.simulated import RS_HEADING, RS_X, RS_Y, clamp_cap, clamp_target, robot_step
from controller.sim.engine.fish_kick import _guppy_step
from controller.sim.engine.fish_walls import _push_off_replica
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@compiled
def _any_positive(a):
    for w in a:
        if w > 0.0:
            return True
    return False


@compiled
def _clamp(v, lim):
    return min(max(v, -lim), lim)


@compiled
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
        rx = rs[RS_X]
        ry = rs[RS_Y]
        rh = rs[RS_HEADING]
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
                        rbin = draw_bin(chi, brng.random())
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
                    corner_index = first_corner_index(corners, rx, ry)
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
                        rbin = draw_bin(chi, brng.random())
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
                        corner_index = (corner_index + 1) % len(corners)
                        burst_is_corner = False
                if not ready:
                    if dist <= bp[B_wait_within]:
                        cx = corners[corner_index][0]
                        cy = corners[corner_index][1]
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
            tx, ty = clamp_target(rp, tx, ty)
        robot_cap = clamp_cap(rp, cmd_cap)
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
        robot_step(rp, rs, hpid, spid, has_target, tx, ty, robot_cap)
        nrx = rs[RS_X]
        nry = rs[RS_Y]
        nrh = rs[RS_HEADING]
        rvx = (nrx - rx_prev) * inv_dt
        rvy = (nry - ry_prev) * inv_dt
        rx_prev = nrx
        ry_prev = nry
        _guppy_step(gp, gs, nrx, nry, rvx, rvy, nrh, rng, nbuf, ubuf, idx, box_present, door_open, lid_present)
        for _ in range(2):
            if _push_off_replica(gp, gs, nrx, nry, nrh, rr, rhl, max_push, box_present, door_open) == 0:
                break
    return step, end_code, trial_start_step
