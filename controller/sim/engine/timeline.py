"""The docs/method.md §2 timeline in the compiled trial: controller/timeline.py's Timeline with the simulated
experimenter (every prompt acknowledged ``reaction_s`` later), one fish and the start box.

Its state is one array (layout TIMELINE_STATE, ``ts``; flags 0/1). The fish has left the box by the
model's rule (geometry.box_depth_cm, timeline.fish_has_left_box).
"""

from __future__ import annotations

import math

from controller.geometry import box_depth_cm
from controller.sim.engine.cache import inlined
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@inlined
def initial_state(ts):
    """The box in place with its lid, the door shut, acclimatisation, nothing prompted."""
    ts.fill(0.0)
    ts[TS_box_present] = 1.0
    ts[TS_lid_present] = 1.0
    ts[TS_stage] = ST_ACCLIM
    ts[TS_due_door] = math.inf
    ts[TS_due_lid] = math.inf
    ts[TS_due_box] = math.inf
    ts[TS_lid_prompt_t] = -1.0
    ts[TS_trial_start_t] = -1.0
    ts[TS_trial_start_step] = -1.0


@inlined
def _acknowledgements(ts, gs, t):
    """The experimenter's acknowledgements that are due, in the order prompted (Timeline._acknowledged)."""
    if ts[TS_due_door] <= t:
        ts[TS_due_door] = math.inf
        ts[TS_door_open] = 1.0
        ts[TS_door_open_t] = t
        ts[TS_stage] = ST_EMERGENCE
    if ts[TS_due_lid] <= t:
        ts[TS_due_lid] = math.inf
        ts[TS_lid_present] = 0.0
    if ts[TS_due_box] <= t:  # SimulatedWorld.remove_box: the fish in the box is free from now on
        ts[TS_due_box] = math.inf
        ts[TS_box_present] = 0.0
        ts[TS_lid_present] = 0.0
        ts[TS_door_open] = 0.0
        if gs[GS_in_box] != 0.0:
            gs[GS_in_box] = 0.0
            if gs[GS_free_since_s] < 0.0:
                gs[GS_free_since_s] = gs[GS_t_s]


@inlined
def _emergence(ts, bp, t, step, fx, fy):
    """The emergence stage's rules; True when the fish has just left the box (the trial starts)."""
    since_door = t - ts[TS_door_open_t]
    if since_door >= bp[B_lid_after_s] and ts[TS_prompted_lid] == 0.0:
        ts[TS_lid_prompt_t] = t
        ts[TS_prompted_lid] = 1.0
        ts[TS_due_lid] = t + bp[B_reaction_s]
    if (ts[TS_lid_prompt_t] >= 0.0 and t - ts[TS_lid_prompt_t] >= bp[B_box_after_s]
            and ts[TS_prompted_box] == 0.0):
        ts[TS_prompted_box] = 1.0
        ts[TS_due_box] = t + bp[B_reaction_s]
    depth = box_depth_cm(bp[B_tank_bcx], bp[B_tank_bcy], bp[B_tank_sx], bp[B_tank_sy], bp[B_tank_leg], fx, fy)
    if depth <= -0.5 * bp[B_body_length_cm]:
        ts[TS_stage] = ST_TRIAL
        ts[TS_trial_start_t] = t
        ts[TS_trial_start_step] = step
        return True
    if since_door >= bp[B_max_emergence_s]:
        ts[TS_stop_requested] = 1.0
    return False


@inlined
def advance(ts, gs, bp, t, step, fx, fy):
    """Timeline.advance at time t (with the stop requested at an earlier step); True when the trial starts
    at this step (the caller starts the behaviour's trial)."""
    if ts[TS_stop_requested] != 0.0:
        ts[TS_stage] = ST_ENDED
        ts[TS_end_code] = END_STOPPED
        return False
    _acknowledgements(ts, gs, t)
    stage = ts[TS_stage]
    if stage == ST_ACCLIM:
        if t >= bp[B_acclimatisation_s] and ts[TS_prompted_door] == 0.0:
            ts[TS_prompted_door] = 1.0
            ts[TS_due_door] = t + bp[B_reaction_s]
    elif stage == ST_EMERGENCE:
        return _emergence(ts, bp, t, step, fx, fy)
    elif stage == ST_TRIAL:
        if t - ts[TS_trial_start_t] >= bp[B_trial_duration_s] - 1e-9:
            ts[TS_stage] = ST_ENDED
            ts[TS_end_code] = END_COMPLETED
    return False
