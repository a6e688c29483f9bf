"""The simulated guppy's parameters and state as typed records: what SimulatedGuppy and its collaborators
read (``fish.p``, built once by controller.sim.guppy.guppy_params) and what crosses to the compiled engine
(controller.sim.engine), whose array layouts are these records' field orders.

Units: cm, s, cm/s, rad, rates per s; per-step factors (decays, steps) are
for the configured dt. States: flags 0/1, ``free_since_s`` -1 while the fish is still in the box.
"""

from __future__ import annotations

from typing import NamedTuple

from controller.rules import layout


@layout
class GuppyParams(NamedTuple):
    """SimulatedGuppy's parameters (docs/method.md §11, docs/guppy-model.md): guppy.guppy_params, the fish's
    ``p`` (SimulatedGuppy.params())."""

    decay: float
    tau_min: float
    tau_mean: float
    v_kick: float
    v_kick_sd: float
    rest_p: float
    rest_mean: float
    v_rest: float
    v_rest_sd: float
    turn_steps: float
    jitter: float
    wob_a: float
    wob_rest: float
    wob_speed: float
    wob_vmax: float
    hw: float
    hh: float
    lim_x: float
    lim_y: float
    gw: float
    lw: float
    ew: float
    gr: float
    alpha: float
    deflect: float
    thig_g: float
    thig_r: float
    rest_refractory: float
    core_radius_cm: float
    core_half_cm: float
    rep_range: float
    rep_gamma: float
    interest0: float
    hab: float
    floor: float
    replica_range: float
    grep: float
    garep: float
    follow_d: float
    follow_gain: float
    follow_vmax: float
    follow_match: float
    follow_pace: float
    follow_esc: float
    follow_start: float
    follow_stop: float
    idle_gain: float
    keep_away: float
    keep_gain: float
    keep_speed: float
    w_slowing: float
    follow_power: float
    join_gain: float
    join_range: float
    follow_pause: float
    welcome_speed: float
    welcome_gain: float
    welcome_kick: float
    welcome_power: float
    welcome_crossing: float
    idle_pause: float
    idle_rest_mean: float
    freeze: float
    u_power: float
    u_gain: float
    u_range: float
    u_decay: float
    zone_r: float
    z0: float
    zmin: float
    zmax: float
    intrusion: float
    grow: float
    shrink: float
    tol: float
    threat_range: float
    speed_scale: float
    dpow: float
    esc_rate: float
    zone_rate: float
    zone_speed: float
    v_esc: float
    esc_sd: float
    esc_steps: float
    refractory: float
    flee_s: float
    flee_speed: float
    w_gain: float
    w_decay: float
    w_sens: float
    bcx: float
    bcy: float
    bsx: float
    bsy: float
    leg: float
    door_half: float
    door_x: float
    door_y: float
    door_open_half: float
    box_clear_cm: float
    exit_x: float
    exit_y: float
    emerge_rate: float
    emerge_pull: float
    emerge_range: float
    lid_urge: float
    patience: float
    door_steer: float
    dt_s: float


@layout
class GuppyState(NamedTuple):
    """SimulatedGuppy's state for one fish alone with the robot (the fish's attributes of the same names):
    SimulatedGuppy.state()."""

    x_cm: float
    y_cm: float
    heading_rad: float
    wobble_rad: float
    body_heading_rad: float
    speed_cm_s: float
    t_s: float
    resting: float
    rest_until: float
    active_until: float
    turn_left: float
    turn_per_step: float
    kick_left: float
    last_kick_t: float
    zone_factor: float
    wariness: float
    refr_left: float
    flee_until: float
    following: float
    in_box: float
    free_since_s: float
    exiting_until: float
    frozen: float
    unease: float
