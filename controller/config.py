"""The one typed configuration of Tankside: every default of docs/method.md lives here.

Each section is a frozen pydantic model that refuses unknown keys, so a typo in a TOML file is reported
with the key's full dotted name. Units are part of every field name (cm, s, cm_s, rad, hz).

Load with :func:`load_config` (TOML file, optional) and print with :func:`dump_config`.
Hot loops must copy the values they need into locals once; never read attributes per step.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator


class ConfigError(ValueError):
    """A configuration file or value that cannot be used; the message names the key."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


# ---------------------------------------------------------------------------------------------- docs/method.md §1, 2
class TankConfig(_Section):
    """docs/method.md §1-2: the experimental area and the start box. World frame: cm, origin at the centre, y up."""

    width_cm: float = Field(100.0, gt=0)
    height_cm: float = Field(100.0, gt=0)
    start_box_corner: Literal["bottom_left", "bottom_right", "top_left", "top_right"] = "bottom_left"
    start_box_leg_cm: float = Field(19.0, gt=0)
    door_width_cm: float = Field(3.0, gt=0)


class ProtocolConfig(_Section):
    """docs/method.md §2: the trial timeline."""

    control_rate_hz: float = Field(25.0, gt=0, le=1000)
    acclimatisation_s: float = Field(60.0, ge=0)
    trial_duration_s: float = Field(600.0, gt=0, le=24 * 3600)
    lid_prompt_after_s: float = Field(180.0, ge=0, description="after the door opened")
    box_prompt_after_s: float = Field(180.0, ge=0, description="after the lid prompt")
    max_emergence_s: float = Field(
        900.0, gt=0, description="a fish still in the box this long after the door opened ends the trial"
    )
    experimenter_reaction_s: float = Field(2.0, ge=0, description="the simulated experimenter's delay")
    fish_body_length_cm: float = Field(3.0, gt=0, description="the whole body must leave the box")
    milling_speed_cm_s: float = Field(8.0, gt=0)
    milling_diameter_cm: float = Field(20.0, gt=0)
    milling_centre_from_door_cm: float = Field(15.0, ge=0)
    # not in the paper: how far ahead on the circle the milling target lies
    milling_lookahead_s: float = Field(1.0, gt=0, description="milling target: this much arc ahead at milling speed")

    @property
    def dt_s(self) -> float:
        return 1.0 / self.control_rate_hz


# ---------------------------------------------------------------------------------------------- docs/method.md §3
class MetricsConfig(_Section):
    """docs/method.md §3: approach speed, avoidance score, follow score."""

    clip_low_cm_s: float = Field(2.5, ge=0, description="v_s")
    clip_high_cm_s: float = Field(10.0, gt=0, description="v_p")
    interaction_zone_cm: float = Field(56.0, gt=0)
    avoidance_beta: float = Field(0.0025, gt=0, le=1)
    avoidance_scale: float = Field(8.0, gt=0, description="s_e")
    avoidance_initial: float = Field(0.5, ge=0, le=1)
    follow_beta: float = Field(0.005, gt=0, le=1)
    follow_scale: float = Field(2.0, gt=0)
    follow_decay: float = Field(3.0, gt=0, description="the 3 in exp(-o_t / 3)")
    follow_initial: float = Field(0.5, ge=0, le=1)

    @model_validator(mode="after")
    def _bounds(self) -> "MetricsConfig":
        if self.clip_high_cm_s <= self.clip_low_cm_s:
            raise ValueError("metrics.clip_high_cm_s must be greater than metrics.clip_low_cm_s")
        return self


# ---------------------------------------------------------------------------------------------- docs/method.md §4
REFERENCE_CAREFULNESS = (
    0.112739, 0.031610, 0.034126, 0.042342, 0.069718,
    0.080316, 0.065151, 0.108997, 0.126346, 0.328655,
)


class CarefulnessConfig(_Section):
    """docs/method.md §4: the carefulness rules of the four modes."""

    eta: float = Field(0.075, gt=0)
    initial: float = Field(0.5, ge=0, le=1)
    baseline: float = Field(0.5, ge=0, le=1, description="b_e")
    form: Literal["integrator", "printed"] = Field(
        "integrator", description="'printed' is the paper's (1-eta) a + eta (E-0.5) dt, which collapses"
    )
    fixed_value: float = Field(0.528, ge=0, le=1)
    reference_distribution: tuple[float, ...] = Field(REFERENCE_CAREFULNESS)

    @field_validator("reference_distribution")
    @classmethod
    def _distribution(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) != 10:
            raise ValueError("needs exactly 10 bin weights")
        if any(w < 0 for w in v) or sum(v) <= 0:
            raise ValueError("weights must be non-negative and not all zero")
        return v


# ---------------------------------------------------------------------------------------------- docs/method.md §5, 6
class ApproachConfig(_Section):
    """docs/method.md §5: the approach phase."""

    target_distance_cm: float = Field(6.0, gt=0)
    max_turn_rad: float = Field(math.pi / 2, ge=0, le=math.pi)
    speed_base: float = Field(0.2, ge=0, description="s_c in s_t = 1 - a_t + s_c")
    v_max_cm_s: float = Field(30.0, gt=0)
    speed_normaliser: float = Field(1.2, gt=0, description="cap = v_max * s_t / speed_normaliser")
    comfort_cm: float = Field(12.0, gt=0)
    too_close_cm: float = Field(6.0, ge=0)
    lead_after_s: float = Field(2.0, ge=0)


class LeadConfig(_Section):
    """docs/method.md §6: the lead phase."""

    corner_inset_cm: float = Field(10.0, gt=0)
    burst_cm: float = Field(15.0, gt=0)
    wait_within_cm: float = Field(28.0, gt=0)
    lose_after_s: float = Field(1.0, ge=0)
    speed_factor: float = Field(0.8717, gt=0)
    # not in the paper: when a burst counts as done
    burst_done_cm: float = Field(1.0, gt=0, description="a burst has ended when the robot is this close to its target")


# ---------------------------------------------------------------------------------------------- docs/method.md §7
class RobotConfig(_Section):
    """docs/method.md §7: the robot and its low-level control (simulated differential drive). See docs/robot.md."""

    wheel_diameter_cm: float = Field(6.4, gt=0)
    wheel_distance_cm: float = Field(8.4, gt=0)
    top_wheel_rpm: float = Field(164.0, gt=0)
    speed_cap_cm_s: float = Field(35.0, gt=0)
    target_margin_cm: float = Field(5.0, ge=0, description="targets are clamped this far inside the walls")
    body_length_cm: float = Field(3.5, gt=0, description="the replica on top of the robot")
    body_radius_cm: float = Field(4.4, ge=0, description="the robot's centre stays this far inside the walls")
    accel_cm_s2: float = Field(40.0, gt=0, description="linear ramp of forward speed")
    decel_cm_s2: float = Field(80.0, gt=0, description="linear ramp down of forward speed")
    rotate_first_rad: float = Field(0.6, gt=0, description="above this heading error the robot turns on the spot")
    max_turn_rate_rad_s: float = Field(6.0, gt=0, description="limit of the heading controller's output")
    motor_time_constant_s: float = Field(0.06, ge=0, description="first-order lag of the wheel motors")
    heading_kp: float = Field(6.0, ge=0)
    heading_ki: float = Field(0.0, ge=0)
    heading_kd: float = Field(0.2, ge=0)
    heading_i_limit: float = Field(1.0, ge=0, description="rad s, anti wind-up")
    speed_kp: float = Field(1.0, ge=0, description="on top of the feed-forward speed reference")
    speed_ki: float = Field(2.0, ge=0)
    speed_kd: float = Field(0.0, ge=0)
    speed_i_limit: float = Field(2.0, ge=0, description="cm, anti wind-up")
    arrive_cm: float = Field(0.5, gt=0)
    hold_when_lost_s: float = Field(1.0, gt=0, description="tracking of the replica (or, in the trial, of the "
                                    "fish) lost this long: the robot holds still until it is back")

    @property
    def wheel_top_speed_cm_s(self) -> float:
        return self.top_wheel_rpm / 60.0 * math.pi * self.wheel_diameter_cm


# ---------------------------------------------------------------------------------------------- docs/method.md §11
class GuppyConfig(_Section):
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
    interest_mean: float = Field(0.6, gt=0, lt=1)
    interest_concentration: float = Field(3.0, gt=0)
    habituation_median_s: float = Field(180.0, gt=0)
    habituation_log_sd: float = Field(0.5, ge=0)
    interest_floor: float = Field(0.05, ge=0, le=1)
    replica_range_cm: float = Field(45.0, gt=0)
    replica_attraction_gamma: float = Field(0.8, ge=0)
    replica_alignment_gamma: float = Field(0.4, ge=0)
    follow_start_rate_per_s: float = Field(0.2, ge=0, description="a following bout starts at this rate x interest")
    follow_stop_rate_per_s: float = Field(0.03, ge=0, description="and ends at this rate x (1 - interest)")
    idle_attraction: float = Field(0.3, ge=0, description="pull towards the replica outside bouts, x interest")
    keep_away_cm: float = Field(20.0, ge=0, description="outside bouts: keeps follow distance + this x (1 - interest)")
    keep_away_gain: float = Field(2.0, ge=0, description="repulsion inside that distance, x (1 - interest)")
    keep_away_speed_cm_s: float = Field(10.0, ge=0, description="kick speed when keeping away, x (1 - interest)")
    follow_distance_cm: float = Field(6.0, gt=0)
    follow_gain_per_s: float = Field(1.0, ge=0, description="catch-up kick speed per cm beyond the follow distance")
    follow_speed_max_cm_s: float = Field(18.0, gt=0)
    follow_speed_match: float = Field(
        0.0, ge=0, le=1, description="in a bout, a kick faster than the catch-up speed is pulled this far down to it"
    )
    # avoidance (gym-guppy adaptive zone, docs/method.md §11) and individual tolerance
    boldness_mean: float = Field(0.5, gt=0, lt=1)
    boldness_concentration: float = Field(4.0, gt=0)
    tolerance_shy_cm_s: float = Field(3.0, ge=0, description="approach speed tolerated by boldness 0")
    tolerance_bold_cm_s: float = Field(12.0, ge=0, description="approach speed tolerated by boldness 1")
    zone_radius_cm: float = Field(25.0, gt=0)
    zone_radius_sd_cm: float = Field(3.0, ge=0)
    zone_boldness_effect: float = Field(0.6, ge=0)
    zone_factor_initial: float = Field(0.6, gt=0)
    zone_factor_min: float = Field(0.35, gt=0)
    zone_factor_max: float = Field(1.0, gt=0)
    zone_intrusion_speed_cm_s: float = Field(1.0, ge=0, description="the zone grows only while the robot comes closer")
    zone_grow: float = Field(1.05, ge=1, description="per step while the robot is inside the zone (gym-guppy)")
    zone_grow_spread: float = Field(0.4, ge=0, lt=1, description="per-fish growth factor 1 + (g-1)(1 +- spread)")
    zone_shrink: float = Field(0.985, gt=0, le=1, description="per step while outside")
    threat_range_cm: float = Field(30.0, gt=0)
    threat_speed_scale_cm_s: float = Field(8.0, gt=0)
    directness_power: float = Field(2.0, ge=0)
    escape_rate_per_s: float = Field(3.0, ge=0)
    zone_escape_rate_per_s: float = Field(1.0, ge=0)
    escape_speed_cm_s: float = Field(25.0, gt=0)
    escape_heading_sd_rad: float = Field(0.4, ge=0)
    escape_turn_s: float = Field(0.08, gt=0)
    escape_refractory_s: float = Field(1.0, ge=0)
    flee_duration_s: float = Field(4.0, ge=0, description="after an escape, keep kicking away from the robot this long")
    flee_speed_cm_s: float = Field(15.0, ge=0, description="kick speed while fleeing")
    wariness_gain: float = Field(0.25, ge=0, le=1, description="added (times 1 - w) at each escape")
    wariness_decay_s: float = Field(180.0, gt=0)
    wariness_sensitisation: float = Field(2.0, ge=0, description="escape hazard x (1 + this * w)")
    # the start box and emergence
    emergence_rate_per_s: float = Field(0.02, ge=0, description="door-seeking hazard of a median fish, door open")
    emergence_boldness_effect: float = Field(1.5, ge=0)
    emergence_log_sd: float = Field(0.8, ge=0)
    emergence_replica_pull: float = Field(1.0, ge=0, description="hazard x (1 + pull * interest * near(replica))")
    emergence_replica_range_cm: float = Field(25.0, gt=0)
    lid_urge_factor: float = Field(1.5, ge=1, description="hazard factor once the lid is removed")
    exit_patience_s: float = Field(15.0, gt=0)
    door_steer: float = Field(0.8, ge=0, le=1, description="fraction of the bearing to the door turned per kick")


# ---------------------------------------------------------------------------------------------- docs/method.md §8
class AnalysisConfig(_Section):
    """docs/method.md §8: follow episodes and the per-trial metrics."""

    follow_threshold: float = Field(0.4, ge=0, le=1)
    bridge_gap_steps: int = Field(200, ge=0)
    min_episode_steps: int = Field(200, ge=0)
    follow_before_approaches_s: float = Field(30.0, ge=0, description="X in 'approaches before X s of following'")


# ---------------------------------------------------------------------------------------------- tracking
class CameraConfig(_Section):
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


class TrackingConfig(_Section):
    """The tracker (controller.tracking): background, detection, identities. Lengths in cm of the tank."""

    threshold: float = Field(35.0, gt=0, le=255, description="background minus frame, grey levels")
    min_area_cm2: float = Field(0.4, gt=0, description="smaller dark blobs are noise")
    max_area_cm2: float = Field(12.0, gt=0, description="larger dark blobs are not animals")
    detect_px_per_cm: float = Field(5.0, gt=0, description="full-frame detection runs subsampled to about this")
    roi_margin_cm: float = Field(2.0, gt=0, description="ROI half-size beyond half a body length")
    roi_mode: bool = Field(True, description="search around the predictions; full frame when a target is lost")
    max_missed_frames: int = Field(5, ge=0, description="a missed target is predicted this many frames, then lost")
    gate_cm: float = Field(6.0, gt=0, description="a blob farther than this from a prediction is not that target")
    velocity_gain: float = Field(0.5, gt=0, le=1, description="constant-velocity filter: velocity update gain")
    heading_min_speed_cm_s: float = Field(2.0, ge=0, description="slower motion says nothing about head and tail")
    heading_flip_frames: int = Field(3, ge=1, description="motion must contradict the heading this long to flip")
    split_iterations: int = Field(4, ge=1, description="k-lines iterations when splitting a merged blob")
    overlap_area_ratio: float = Field(
        0.85, gt=0, le=1, description="a merged blob smaller than this x the bodies' areas: they overlap"
    )
    background_samples: int = Field(25, ge=3, description="frames in the initial median background")
    background_rate: float = Field(0.05, ge=0, le=1, description="slow background update per stripe visit")
    background_stripes: int = Field(50, ge=1, description="each update visits one stripe of rows")
    background_every_frames: int = Field(5, ge=1, description="one stripe update every this many frames")
    identity_margin_cm: float = Field(0.5, ge=0, description="accuracy report: how much nearer another truth must be")
    identity_min_frames: int = Field(3, ge=1, description="accuracy report: a switch lasts at least this many frames")


class TanksideConfig(_Section):
    """Everything configurable, with the documented defaults. Sections mirror docs/method.md."""

    tank: TankConfig = TankConfig()
    protocol: ProtocolConfig = ProtocolConfig()
    metrics: MetricsConfig = MetricsConfig()
    carefulness: CarefulnessConfig = CarefulnessConfig()
    approach: ApproachConfig = ApproachConfig()
    lead: LeadConfig = LeadConfig()
    robot: RobotConfig = RobotConfig()
    guppy: GuppyConfig = GuppyConfig()
    analysis: AnalysisConfig = AnalysisConfig()
    camera: CameraConfig = CameraConfig()
    tracking: TrackingConfig = TrackingConfig()

    @property
    def dt_s(self) -> float:
        return self.protocol.dt_s

    def with_trial_duration(self, trial_duration_s: float) -> "TanksideConfig":
        """This configuration with another trial duration (an experiment's), validated as in a file."""
        try:
            protocol = ProtocolConfig(**{**dict(self.protocol), "trial_duration_s": trial_duration_s})
        except ValidationError as err:
            raise ConfigError(f"bad configuration: protocol.{_describe(err)}") from None
        return self.model_copy(update={"protocol": protocol})


def _describe(err: ValidationError) -> str:
    parts = []
    for e in err.errors():
        key = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key"
        parts.append(f"{key}: {msg}")
    return "; ".join(parts)


def config_from_dict(data: dict) -> TanksideConfig:
    """Build a configuration from nested dicts (TOML tables); raises ConfigError naming the bad key."""
    try:
        return TanksideConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(f"bad configuration: {_describe(err)}") from None


def load_config(path: str | Path | None = None, overrides: dict | None = None) -> TanksideConfig:
    """The documented defaults, updated by a TOML file and then by ``overrides`` (nested dicts)."""
    data: dict = {}
    if path is not None:
        p = Path(path)
        try:
            with p.open("rb") as fh:
                data = tomllib.load(fh)
        except FileNotFoundError:
            raise ConfigError(f"configuration file not found: {p}") from None
        except tomllib.TOMLDecodeError as err:
            raise ConfigError(f"configuration file {p} is not valid TOML: {err}") from None
    if overrides:
        data = _merge(data, overrides)
    return config_from_dict(data)


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = v
    return out


def config_to_dict(cfg: TanksideConfig) -> dict:
    return cfg.model_dump(mode="json")


def dump_config(cfg: TanksideConfig) -> str:
    """The configuration as TOML; ``load_config`` of this text gives the same configuration."""
    return tomli_w.dumps(config_to_dict(cfg))
