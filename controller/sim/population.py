"""Individual differences of simulated guppies, drawn from a seeded population (docs/method.md §11).

Each fish gets a :class:`GuppyTraits` record at the start of a simulation. The traits are drawn from the
distributions of ``cfg.guppy`` (documented with their sources in docs/guppy-model.md) with the numpy
Generator passed in, so the same seed gives the same fish.

- boldness in [0, 1] (Beta): bolder fish tolerate faster approaches (``tolerance_cm_s`` grows linearly with
  boldness), have a smaller personal zone, and leave the start box sooner;
- initial interest in the replica in [0, 1] (Beta) and a habituation time (log-normal): the interest fades
  over the trial towards a floor;
- activity: the median kick speed (log-normal) and the chance per kick to pause (Beta);
- the personal zone (gym-guppy's adaptive zone): its radius and growth factor vary per fish.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from controller.sim.config import GuppyConfig


@dataclass(frozen=True, slots=True)
class GuppyTraits:
    boldness: float
    interest0: float
    habituation_s: float
    kick_speed_cm_s: float
    rest_probability: float
    zone_radius_cm: float
    zone_grow: float
    tolerance_cm_s: float
    emergence_drive: float
    body_length_cm: float


def tolerance_from_boldness(cfg: GuppyConfig, boldness: float) -> float:
    """docs/method.md §11: the robot approach speed (cm/s) a fish tolerates grows linearly with boldness."""
    return cfg.tolerance_shy_cm_s + boldness * (cfg.tolerance_bold_cm_s - cfg.tolerance_shy_cm_s)


def _beta_from_mean(rng: np.random.Generator, mean: float, concentration: float) -> float:
    a = mean * concentration
    b = (1.0 - mean) * concentration
    return float(rng.beta(a, b))


def draw_traits(cfg: GuppyConfig, rng: np.random.Generator, boldness: float | None = None) -> GuppyTraits:
    """One fish. ``boldness`` may be fixed (tests); everything else is drawn."""
    if boldness is None:
        boldness = _beta_from_mean(rng, cfg.boldness_mean, cfg.boldness_concentration)
    boldness = min(max(float(boldness), 0.0), 1.0)
    interest0 = _beta_from_mean(rng, cfg.interest_mean, cfg.interest_concentration)
    habituation_s = cfg.habituation_median_s * math.exp(cfg.habituation_log_sd * float(rng.standard_normal()))
    z = min(max(float(rng.standard_normal()), -cfg.trait_truncation_sd), cfg.trait_truncation_sd)
    kick_speed = cfg.kick_speed_median_cm_s * math.exp(cfg.kick_speed_fish_log_sd * z)
    rest_p = _beta_from_mean(rng, cfg.rest_probability_mean, cfg.rest_probability_concentration)
    zone_r = cfg.zone_radius_cm * (1.0 + cfg.zone_boldness_effect * (0.5 - boldness))
    zone_r = max(0.5, zone_r + cfg.zone_radius_sd_cm * float(rng.standard_normal()))
    grow = 1.0 + (cfg.zone_grow - 1.0) * (1.0 + cfg.zone_grow_spread * (2.0 * float(rng.random()) - 1.0))
    drive = math.exp(cfg.emergence_boldness_effect * (boldness - 0.5)
                     + cfg.emergence_log_sd * float(rng.standard_normal()))
    body = max(1.5, cfg.body_length_cm + cfg.body_length_sd_cm * float(rng.standard_normal()))
    return GuppyTraits(
        boldness=boldness,
        interest0=interest0,
        habituation_s=habituation_s,
        kick_speed_cm_s=kick_speed,
        rest_probability=rest_p,
        zone_radius_cm=zone_r,
        zone_grow=grow,
        tolerance_cm_s=tolerance_from_boldness(cfg, boldness),
        emergence_drive=drive,
        body_length_cm=body,
    )


def draw_population(cfg: GuppyConfig, rng: np.random.Generator, n: int) -> list[GuppyTraits]:
    """``n`` fish of one simulated experiment."""
    return [draw_traits(cfg, rng) for _ in range(n)]
