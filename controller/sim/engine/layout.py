"""The layouts of the engine's parameter and state arrays, and the record codes (controller.record).

Each name list gives one array's layout; its index constants (``G_<name>``, ``GS_<name>``, ``R_``, ``RS_``,
``B_``) are module constants, which numba freezes at compile time (this file is part of the engine's cache
key, controller/sim/engine/cache.py).
"""

from __future__ import annotations

import math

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

# the behaviour's state in the compiled trial (controller/sim/engine/behaviour.py; flags 0/1)
BEHAVIOUR_STATE = (
    "phase", "care", "rbin", "rt0", "has_t0", "near_steps", "far_steps", "cap", "avoid", "follow", "primed",
    "sfx", "sfy", "srx", "sry", "corner_index", "has_burst", "burst_x", "burst_y", "burst_is_corner",
    "has_target", "tx", "ty", "cmd_cap",
)
# the timeline's state in the compiled trial (controller/sim/engine/timeline.py; flags 0/1)
TIMELINE_STATE = (
    "box_present", "lid_present", "door_open", "stage", "due_door", "due_lid", "due_box", "prompted_door",
    "prompted_lid", "prompted_box", "lid_prompt_t", "door_open_t", "trial_start_t", "trial_start_step",
    "stop_requested", "end_code",
)


# record codes (controller.record.Stage / Phase)
ST_ACCLIM, ST_EMERGENCE, ST_TRIAL, ST_ENDED = 0, 1, 2, 3
PH_MILLING, PH_APPROACH, PH_LEAD, PH_STOPPED = 0, 1, 2, 3
END_COMPLETED, END_STOPPED = 1, 2


_PI = math.pi
_TWO_PI = 2.0 * math.pi
_SQRT_HALF = math.sqrt(0.5)
_SQRT_TWO = math.sqrt(2.0)

for _prefix, _names in (("G", GUPPY_PARAMS), ("GS", GUPPY_STATE), ("B", BEHAVIOUR_PARAMS),
                        ("BS", BEHAVIOUR_STATE), ("TS", TIMELINE_STATE)):
    for _i, _n in enumerate(_names):
        globals()[f"{_prefix}_{_n.lstrip('_')}"] = _i


__all__ = [n for n in list(globals()) if n[:1].isupper() or (n[:1] == "_" and n[1:2].isupper())]
