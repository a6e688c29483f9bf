"""The simulation's configuration sections: the simulated guppy ([guppy], docs/method.md §11) and the
simulated top camera ([camera]). Part of controller.config.TanksideConfig; the TOML keys are the fields.
"""

from __future__ import annotations

from pydantic import Field

from controller.config_section import Section


class GuppyConfig(Section):
    """docs/method.md §11: the simulated guppy. Each parameter's source or calibration is in docs/guppy-model.md."""

    # burst-and-coast swimming (Calovi et al. 2018; speeds calibrated on the real live pairs, docs/method.md §11)
    body_length_cm: float = Field(3.0, gt=0)
    body_width_ratio: float = Field(0.17, gt=0, lt=1, description="body width / length (passing the door)")
    body_length_sd_cm: float = Field(0.3, ge=0)
    kick_tau_min_s: float = Field(0.2, gt=0)
    kick_tau_mean_s: float = Field(0.525, gt=0)
    coast_decay_s: float = Field(0.8, gt=0)
    kick_speed_median_cm_s: float = Field(12.808, gt=0, description="population median of a fish's kick speed")
    kick_speed_fish_log_sd: float = Field(0.268, ge=0, description="between fish")
    trait_truncation_sd: float = Field(1.082, gt=0, description="a fish's kick speed is drawn within +- this many sd")
    kick_speed_kick_log_sd: float = Field(0.133, ge=0, description="between kicks of one fish")
    rest_probability_mean: float = Field(0.101, gt=0, lt=1, description="chance per kick to start a pause")
    rest_probability_concentration: float = Field(2.987, gt=0)
    rest_mean_s: float = Field(5.0, gt=0)
    rest_refractory_s: float = Field(5.0, ge=0, description="after a pause, at least this long active")
    rest_kick_speed_cm_s: float = Field(1.5, ge=0, description="median kick speed during a pause")
    rest_kick_log_sd: float = Field(0.6, ge=0, description="between kicks during a pause")
    turn_spread_s: float = Field(0.162, gt=0, description="a kick's heading change is spread over this time")
    heading_jitter_rad: float = Field(0.0, ge=0, description="per-step noise sd of the swimming direction")
    wobble_time_s: float = Field(0.2, gt=0, description="body-axis undulation: AR(1) correlation time")
    wobble_rest_rad: float = Field(0.07, ge=0, description="undulation sd of a fish at rest")
    wobble_per_cm_s_rad: float = Field(0.006, ge=0, description="undulation sd added per cm/s of speed")
    wobble_speed_max_cm_s: float = Field(15.0, gt=0)
    # walls and noise (Calovi et al. 2018)
    wall_gamma: float = Field(0.42, ge=0)
    wall_length_cm: float = Field(5.303, gt=0)
    wall_epsilon: float = Field(0.7, ge=0)
    noise_gamma: float = Field(0.268, ge=0)
    noise_wall_alpha: float = Field(0.66, ge=0, le=1, description="noise reduced near a wall by (1 - alpha f_w)")
    thigmotaxis_gamma: float = Field(0.195, ge=0, description="turn towards the nearest wall when far from it")
    thigmotaxis_distance_cm: float = Field(13.806, gt=0)
    wall_deflection_rad: float = Field(0.3, ge=0, le=1.5, description="at a wall: slide along it, turned this much away")
    wall_clearance_cm: float = Field(1.767, ge=0, description="a fish's centre stays this far inside the walls")
    # fish-fish interaction (Calovi et al. 2018 forms; gains calibrated on the pairs)
    attraction_gamma: float = Field(0.745, ge=0)
    attraction_length_cm: float = Field(20.0, gt=0)
    attraction_d0_cm: float = Field(3.0, gt=0)
    alignment_gamma: float = Field(0.52, ge=0)
    alignment_length_cm: float = Field(10.0, gt=0)
    speed_matching_gain: float = Field(0.735, ge=0, description="kick speed x (1 + gain * cos(psi) * (d - d0) / l_a)")
    wake_distance_cm: float = Field(15.872, gt=0, description="a resting fish wakes when an active mate is farther")
    rest_contagion: float = Field(0.077, ge=0, le=1, description="added to the pause chance per resting mate nearby")
    # bodies do not overlap (fish-fish and fish-replica; real live pairs: centres < 1 cm apart in 0.5 % of frames)
    contact_distance_cm: float = Field(
        0.8, ge=0, description="hard core: body axes (capsules) of a 3 cm body at least this far apart"
    )
    contact_push_speed_cm_s: float = Field(
        8.0, gt=0, description="a deep overlap (axes crossing) is undone at most this fast, no jumps"
    )
    repulsion_range_cm: float = Field(3.0, ge=0, description="soft repulsion from bodies nearer than this")
    repulsion_gamma: float = Field(0.6, ge=0, description="turn away from a near body at a kick, x (1 - d / range)")
    repulsion_brake: float = Field(
        0.5, ge=0, le=1, description="kick speed x (1 - brake (1 - d / range) cos psi) for a near body ahead"
    )
    # the replica: attraction, following, interest (paper: most following in the first 3 minutes)
    interest_mean: float = Field(0.7105, gt=0, lt=1)
    interest_concentration: float = Field(5.021, gt=0)
    habituation_median_s: float = Field(253.6, gt=0)
    habituation_log_sd: float = Field(0.5, ge=0)
    interest_floor: float = Field(0.2811, ge=0, le=1)
    replica_range_cm: float = Field(43.43, gt=0)
    replica_attraction_gamma: float = Field(0.4, ge=0)
    replica_alignment_gamma: float = Field(0.08402, ge=0)
    follow_start_rate_per_s: float = Field(0.4158, ge=0, description="a following bout starts at this rate x interest")
    follow_join_gain: float = Field(8.4, ge=0, description="bout start rate x (1 + this * (1 - d / follow_join_range_cm)) with the replica near: a fish joins a replica that has come close")
    follow_join_range_cm: float = Field(12.0, gt=0, description="within this distance the replica invites joining it")
    follow_stop_rate_per_s: float = Field(0.003579, ge=0, description="and ends at this rate x (1 - interest)")
    follow_interest_power: float = Field(1.628, ge=1, le=4, description="bout start ~ interest^k, end ~ (1 - interest) / interest^(k - 1)")
    idle_attraction: float = Field(1.92, ge=0, description="pull towards the replica outside bouts, x interest")
    keep_away_cm: float = Field(3.773, ge=0, description="outside bouts: keeps follow distance + this x (1 - interest)")
    keep_away_gain: float = Field(0.2016, ge=0, description="repulsion inside that distance, x (1 - interest)")
    keep_away_speed_cm_s: float = Field(8.301, ge=0, description="kick speed when keeping away, x (1 - interest)")
    follow_distance_cm: float = Field(7.1, gt=0)
    follow_gain_per_s: float = Field(0.1377, ge=0, description="catch-up kick speed per cm beyond the follow distance")
    follow_speed_max_cm_s: float = Field(15.73, gt=0)
    follow_escape_factor: float = Field(
        1.0, ge=0, le=1, description="in a following bout, the escape hazard from the replica x this (1: as outside "
        "a bout; 0: a following fish does not flee the leader it follows)")
    follow_coast_pace: float = Field(
        0.0, ge=0, le=1, description="in a bout, the catch-up speed is the fish's mean speed over the coming kick "
        "(it coasts down from its kick speed): kick speed = catch-up speed / (1 - this + this x the kick's mean "
        "coasting factor) (0: the kick speed itself)")
    welcome_speed_cm_s: float = Field(
        0.0, ge=0, description="outside a bout, a replica slower than this invites a calm fish to swim up to it: "
        "welcome w = calm x max(0, 1 - robot speed / this) (0: no welcome)")
    welcome_unease_power: float = Field(
        1.0, ge=0, description="the welcome's calm: (1 - wariness) x (1 - unease)^this (0: wariness alone)")
    welcome_crossing_power: float = Field(
        0.0, ge=0, description="the welcome x (1 - |cos|)^this, cos between the replica's heading and its bearing to "
        "the fish: a replica turned across the fish welcomes, one facing it or leading away does not (0: any)")
    welcome_gain: float = Field(0.0, ge=0, description="the welcome's pull towards the replica, x w (added to the idle pull)")
    welcome_kick_speed_cm_s: float = Field(
        0.0, ge=0, description="a welcomed fish beyond its keeping distance kicks at least this x w towards the replica")
    follow_speed_match: float = Field(
        0.879, ge=0, le=1, description="in a bout, a kick faster than the catch-up speed is pulled this far down to it"
    )
    # avoidance (gym-guppy adaptive zone, docs/method.md §11) and individual tolerance
    boldness_mean: float = Field(0.5, gt=0, lt=1)
    boldness_concentration: float = Field(2.319, gt=0)
    tolerance_shy_cm_s: float = Field(3.371, ge=0, description="approach speed tolerated by boldness 0")
    tolerance_bold_cm_s: float = Field(8.947, ge=0, description="approach speed tolerated by boldness 1")
    zone_radius_cm: float = Field(15.75, gt=0)
    zone_radius_sd_cm: float = Field(3.0, ge=0)
    zone_boldness_effect: float = Field(0.6, ge=0)
    zone_factor_initial: float = Field(0.3549, gt=0)
    zone_factor_min: float = Field(0.6378, gt=0)
    zone_factor_max: float = Field(1.0, gt=0)
    zone_intrusion_speed_cm_s: float = Field(2.384, ge=0, description="the zone grows only while the robot comes closer")
    zone_grow: float = Field(1.05, ge=1, description="per step while the robot is inside the zone (gym-guppy)")
    zone_grow_spread: float = Field(0.4, ge=0, lt=1, description="per-fish growth factor 1 + (g-1)(1 +- spread)")
    zone_shrink: float = Field(0.985, gt=0, le=1, description="per step while outside")
    threat_range_cm: float = Field(17.56, gt=0)
    threat_speed_scale_cm_s: float = Field(4.338, gt=0)
    directness_power: float = Field(1.347, ge=0)
    escape_rate_per_s: float = Field(3.373, ge=0)
    zone_escape_rate_per_s: float = Field(0.3401, ge=0)
    zone_escape_speed_cm_s: float = Field(
        1.378, ge=0, description="the zone hazard is the full zone rate for a robot coming closer at least this fast, "
        "in proportion below (0: whatever its speed)")
    escape_speed_cm_s: float = Field(25.0, gt=0)
    escape_heading_sd_rad: float = Field(0.4, ge=0)
    escape_turn_s: float = Field(0.08, gt=0)
    escape_refractory_s: float = Field(5.271, ge=0)
    flee_duration_s: float = Field(2.896, ge=0, description="after an escape, keep kicking away from the robot this long")
    follow_pause_after_escape_s: float = Field(
        21.56, ge=0, description="after an escape, no following bout starts for this long (a fish in flight does not join)")
    flee_speed_cm_s: float = Field(16.55, ge=0, description="kick speed while fleeing")
    wariness_gain: float = Field(0.1901, ge=0, le=1, description="added (times 1 - w) at each escape")
    wariness_decay_s: float = Field(262.2, gt=0)
    wariness_sensitisation: float = Field(7.008, gt=-1, description="escape hazard x (1 + this * w); below 0 escapes habituate")
    wariness_slowing: float = Field(0.6768, ge=0, lt=1, description="outside a following bout, kick speed x (1 - this * w): a frightened fish swims less")
    unease_gain_per_s: float = Field(48.86, ge=0, description="outside a bout, dU/dt = r (1 - U) with r = this x (u - tolerance) / threat_speed_scale_cm_s x (1 - d / unease_range_cm) for a robot coming closer faster than tolerated (0: no unease)")
    unease_range_cm: float = Field(18.08, gt=0, description="a robot within this distance can unsettle the fish")
    unease_decay_s: float = Field(15.74, gt=0, description="unease decays over this time, once the fish is out of the box")
    unease_power: float = Field(7.653, ge=0, description="the fish's calm (1 - wariness) x (1 - unease)^this multiplies its interest")
    unease_initial: float = Field(0.7729, ge=0, le=1, description="unease of the shyest fish on leaving the box, x (1 - boldness)")
    idle_pause_factor: float = Field(1.993, ge=0, description="out of the box with the replica in the tank and outside a following bout, the chance per kick to pause x this (a lone fish that does not follow rests)")
    idle_pause_length_factor: float = Field(1.598, gt=0, description="and such a pause lasts x this on average")
    freeze_chance_per_kick: float = Field(
        0.1227, ge=0, le=1, description="out of the box with the replica in the tank and outside a following bout, a "
        "chance per kick, whatever the fish's own pauses, to freeze: a pause as long as an idle pause, after which "
        "it may freeze again at once, that keeping away does not end (0: no freezing)")
    # the start box and emergence
    emergence_rate_per_s: float = Field(0.02, ge=0, description="door-seeking hazard of a median fish, door open")
    emergence_boldness_effect: float = Field(1.5, ge=0)
    emergence_log_sd: float = Field(0.8, ge=0)
    emergence_replica_pull: float = Field(1.0, ge=0, description="hazard x (1 + pull * interest * near(replica))")
    emergence_replica_range_cm: float = Field(25.0, gt=0)
    lid_urge_factor: float = Field(1.5, ge=1, description="hazard factor once the lid is removed")
    exit_patience_s: float = Field(15.0, gt=0)
    door_steer: float = Field(0.8, ge=0, le=1, description="fraction of the bearing to the door turned per kick")


class CameraConfig(Section):
    """The simulated top camera (controller.sim.camera): what the rendered frames look like.

    Grey levels are 0..255; the image is square and shows the tank plus ``margin_cm`` of wall on each side.
    """

    resolution_px: int = Field(1024, ge=64, le=2040)
    margin_cm: float = Field(4.0, ge=0, description="wall visible around the 100 x 100 cm area")
    floor_level: float = Field(190.0, ge=0, le=255)
    wall_level: float = Field(90.0, ge=0, le=255)
    lighting_falloff: float = Field(0.18, ge=0, lt=1, description="relative darkening at the image corners")
    lighting_gradient: float = Field(0.06, ge=0, lt=1, description="relative left-right lighting gradient")
    box_wall_level: float = Field(120.0, ge=0, le=255, description="the start box's hypotenuse wall")
    box_wall_cm: float = Field(0.5, gt=0, description="thickness of the box wall seen from above")
    lid_darkening: float = Field(0.08, ge=0, lt=1, description="the box lid tints the floor under it")
    fish_level: float = Field(55.0, ge=0, le=255)
    robot_level: float = Field(40.0, ge=0, le=255, description="the replica is painted a little darker")
    body_width_ratio: float = Field(0.22, gt=0, le=1, description="body width / body length")
    noise_sigma: float = Field(3.0, ge=0, description="sensor noise, grey levels")
    noise_bank_size: int = Field(8, ge=1, le=64, description="precomputed noise frames, rotated per frame")
    blur_sigma_cm: float = Field(0.04, ge=0, description="slight optical blur")
