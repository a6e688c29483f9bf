"""The one typed configuration of Tankside: every default of docs/method.md lives here.

The method's sections (docs/method.md §1-8) are defined below; the simulation's ([guppy], [camera]) next
to the simulation in controller/sim/config.py, the tracker's ([tracking]) in controller/tracking/config.py.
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
from pydantic import Field, ValidationError, field_validator, model_validator

from controller.config_section import Section
from controller.sim.config import CameraConfig, GuppyConfig
from controller.tracking.config import TrackingConfig


class ConfigError(ValueError):
    """A configuration file or value that cannot be used; the message names the key."""


MAX_TRIAL_DURATION_S = 24 * 3600  # the longest trial a configuration (or an experiment) may ask for


# ---------------------------------------------------------------------------------------------- docs/method.md §1, 2
class TankConfig(Section):
    """docs/method.md §1-2: the experimental area and the start box. World frame: cm, origin at the centre, y up."""

    width_cm: float = Field(100.0, gt=0)
    height_cm: float = Field(100.0, gt=0)
    start_box_corner: Literal["bottom_left", "bottom_right", "top_left", "top_right"] = "bottom_left"
    start_box_leg_cm: float = Field(19.0, gt=0)
    door_width_cm: float = Field(3.0, gt=0)


class ProtocolConfig(Section):
    """docs/method.md §2: the trial timeline."""

    control_rate_hz: float = Field(25.0, gt=0, le=1000)
    acclimatisation_s: float = Field(60.0, ge=0)
    trial_duration_s: float = Field(600.0, gt=0, le=MAX_TRIAL_DURATION_S)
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
class MetricsConfig(Section):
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


class CarefulnessConfig(Section):
    """docs/method.md §4: the carefulness rules of the four modes."""

    eta: float = Field(0.075, gt=0)
    initial: float = Field(0.5, ge=0, le=1)
    baseline: float = Field(0.5, ge=0, le=1, description="b_e")
    form: Literal["integrator", "printed"] = Field(
        "integrator", description="'printed' is the paper's (1-eta) a + eta (E-0.5) dt, which collapses"
    )
    fixed_value: float = Field(0.528, ge=0, le=1)
    reference_distribution: tuple[float, ...] = Field(REFERENCE_CAREFULNESS)
    random_correction: Literal["approach", "held"] = Field(
        "held", description="random: chi_k corrected by the time bin k was held (its approach and the lead after "
                            "it) before the next draw ('held'), or by the approach phase's length at its end "
                            "('approach')"
    )

    @field_validator("reference_distribution")
    @classmethod
    def _distribution(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if len(v) != 10:
            raise ValueError("needs exactly 10 bin weights")
        if any(w < 0 for w in v) or sum(v) <= 0:
            raise ValueError("weights must be non-negative and not all zero")
        return v


# ---------------------------------------------------------------------------------------------- docs/method.md §5, 6
class ApproachConfig(Section):
    """docs/method.md §5: the approach phase."""

    target_distance_cm: float = Field(6.0, gt=0)
    max_turn_rad: float = Field(math.pi / 2, ge=0, le=math.pi)
    speed_base: float = Field(0.2, ge=0, description="s_c in s_t = 1 - a_t + s_c")
    v_max_cm_s: float = Field(30.0, gt=0)
    speed_normaliser: float = Field(1.2, gt=0, description="cap = v_max * s_t / speed_normaliser")
    comfort_cm: float = Field(12.0, gt=0)
    too_close_cm: float = Field(6.0, ge=0)
    lead_after_s: float = Field(2.0, ge=0)


class LeadConfig(Section):
    """docs/method.md §6: the lead phase."""

    corner_inset_cm: float = Field(10.0, gt=0)
    burst_cm: float = Field(15.0, gt=0)
    wait_within_cm: float = Field(28.0, gt=0)
    lose_after_s: float = Field(1.0, ge=0)
    speed_factor: float = Field(0.8717, gt=0)
    # not in the paper: when a burst counts as done
    burst_done_cm: float = Field(1.0, gt=0, description="a burst has ended when the robot is this close to its target")
    first_corner_away: bool = Field(
        False, description="the first corner of a lead is the first one clockwise (from the next) whose direction "
        "from the robot points away from the fish, so the first burst does not drive at the fish (false: the next "
        "corner clockwise from the robot)")


# ---------------------------------------------------------------------------------------------- docs/method.md §7
class RobotConfig(Section):
    """docs/method.md §7: the robot and its low-level control (simulated differential drive). See docs/robot.md."""

    wheel_diameter_cm: float = Field(6.4, gt=0)
    wheel_distance_cm: float = Field(8.4, gt=0)
    top_wheel_rpm: float = Field(164.0, gt=0)
    speed_cap_cm_s: float = Field(35.0, gt=0)
    target_margin_cm: float = Field(5.0, ge=0, description="targets are clamped this far inside the walls")
    body_length_cm: float = Field(3.5, gt=0, description="the replica on top of the robot")
    body_radius_cm: float = Field(4.4, ge=0, description="the robot's centre stays this far inside the walls")
    accel_cm_s2: float = Field(15.0, gt=0, description="linear ramp of forward speed (calibrated on the real "
                               "robot trial: benchmarks/calibrate_robot.py)")
    decel_cm_s2: float = Field(25.0, gt=0, description="linear ramp down of forward speed (calibrated likewise)")
    rotate_first_rad: float = Field(0.6, gt=0, description="above this heading error the robot turns on the spot")
    max_turn_rate_rad_s: float = Field(3.0, gt=0, description="limit of the heading controller's output "
                                       "(calibrated with heading_kp on the real robot trial's turn rates)")
    motor_time_constant_s: float = Field(0.06, ge=0, description="first-order lag of the wheel motors")
    heading_kp: float = Field(1.0, ge=0, description="turn rate (rad/s) per rad of heading error (calibrated: "
                              "benchmarks/calibrate_robot.py --turning)")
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


# ---------------------------------------------------------------------------------------------- docs/method.md §8
class AnalysisConfig(Section):
    """docs/method.md §8: follow episodes and the per-trial metrics."""

    follow_threshold: float = Field(0.4, ge=0, le=1)
    bridge_gap_steps: int = Field(200, ge=0)
    min_episode_steps: int = Field(200, ge=0)
    follow_before_approaches_s: float = Field(30.0, ge=0, description="X in 'approaches before X s of following'")


class TanksideConfig(Section):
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
