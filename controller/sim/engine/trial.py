"""The compiled trial: loop.TrialRun.step to the end of one trial (docs/method.md §2 timeline, the behaviour
of §3-§7, the world's step with the simulated guppy of §11 and the robot of §7)."""

from __future__ import annotations

import numpy as np

from controller.robot.simulated import RS_HEADING, RS_X, RS_Y, clamp_cap, clamp_target, robot_step
from controller.sim.engine import behaviour, timeline
from controller.sim.engine.cache import compiled, inlined
from controller.sim.engine.fish_kick import _guppy_step
from controller.sim.engine.fish_walls import _push_off_replica
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@inlined
def _advance_world(gp, gs, rp, rs, hpid, spid, bp, ts, bs, rng, nbuf, ubuf, idx, prev, inv_dt):
    """SimulatedWorld.command and advance: the robot steps towards the command, the fish steps with the
    robot's new pose and velocity, then the hard core (two passes at the most)."""
    has_target = bs[BS_has_target] != 0.0
    tx = bs[BS_tx]
    ty = bs[BS_ty]
    if has_target:
        tx, ty = clamp_target(rp, tx, ty)
    robot_step(rp, rs, hpid, spid, has_target, tx, ty, clamp_cap(rp, bs[BS_cmd_cap]))
    nrx = rs[RS_X]
    nry = rs[RS_Y]
    nrh = rs[RS_HEADING]
    rvx = (nrx - prev[0]) * inv_dt
    rvy = (nry - prev[1]) * inv_dt
    prev[0] = nrx
    prev[1] = nry
    box_present = ts[TS_box_present] != 0.0
    door_open = ts[TS_door_open] != 0.0
    _guppy_step(gp, gs, nrx, nry, rvx, rvy, nrh, rng, nbuf, ubuf, idx, box_present, door_open,
                ts[TS_lid_present] != 0.0)
    for _ in range(2):
        if _push_off_replica(gp, gs, nrx, nry, nrh, bp[B_robot_core_r], bp[B_robot_core_half], bp[B_max_push_cm],
                             box_present, door_open) == 0:
            break


@compiled
def run_trial(mode, gp, gs, rp, rs, hpid, spid, bp, corners, reference, rng, nbuf, ubuf, idx, brng, n_max,
              rx_prev, ry_prev, out_fish, out_robot, out_codes, out_values):
    """The timeline of loop.TrialRun.step (simulated experimenter, one fish, start box) with the behaviour
    of behaviour/machine.py in ``mode`` (0 competent, 1 fixed, 2 random, 3 inverse). Fills, per step, the
    observed fish (x, y, heading) and robot (x, y, heading), the stage and phase codes and the carefulness,
    avoidance and follow scores; returns (steps, end code, trial start step or -1)."""
    dt = gp[G_dt_s]
    inv_dt = 1.0 / dt
    ts = np.empty(len(TIMELINE_STATE))
    timeline.initial_state(ts)
    bs = np.empty(len(BEHAVIOUR_STATE))
    behaviour.initial_state(bs, bp, mode)
    chi = reference.copy()
    prev = np.array([rx_prev, ry_prev])
    step = 0
    while step < n_max:
        t = step * dt
        fx = gs[GS_x_cm]  # observe
        fy = gs[GS_y_cm]
        fh = gs[GS_body_heading_rad]
        rx = rs[RS_X]
        ry = rs[RS_Y]
        if timeline.advance(ts, gs, bp, t, step, fx, fy):
            behaviour.start_trial(bs, bp, chi, reference, mode, brng, t)
        stage = ts[TS_stage]
        if stage == ST_TRIAL:
            behaviour.trial_step(bs, bp, corners, chi, reference, mode, brng, t, dt, fx, fy, fh, rx, ry)
        elif stage == ST_ENDED:
            behaviour.stop(bs, bp, chi, reference, mode, t)
        else:
            behaviour.mill(bs, bp, rx, ry)
        out_fish[step, 0] = fx  # record
        out_fish[step, 1] = fy
        out_fish[step, 2] = fh
        out_robot[step, 0] = rx
        out_robot[step, 1] = ry
        out_robot[step, 2] = rs[RS_HEADING]
        out_codes[step, 0] = int(stage)
        out_codes[step, 1] = int(bs[BS_phase])
        out_values[step, 0] = bs[BS_care]
        out_values[step, 1] = bs[BS_avoid]
        out_values[step, 2] = bs[BS_follow]
        step += 1
        if stage == ST_ENDED:
            break
        _advance_world(gp, gs, rp, rs, hpid, spid, bp, ts, bs, rng, nbuf, ubuf, idx, prev, inv_dt)
    return step, int(ts[TS_end_code]), int(ts[TS_trial_start_step])
