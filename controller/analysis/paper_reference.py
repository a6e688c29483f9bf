"""The paper's results (docs/method.md §9), as reference values for in-silico comparisons.

Per-trial medians of the two main experiments (E1: competent vs fixed, 46 trials; E2: competent vs random,
40 trials), the figures pooled over all 86 trials and the pre-trials' reference distribution of the
competent robot's carefulness (docs/method.md §4). Keys are the per-trial summary keys of
docs/method.md §8 (``controller.analysis.summary.summarise``).

Carefulness: the paper's text gives "median: 0.53/0.59" for "the socially competent robot ... compared to
fixed mode". The fixed robot uses 0.528 in every approach, so 0.53 is the fixed mode and 0.59 the
competent one (the sentence lists them control first).
"""

from __future__ import annotations

from controller.config import REFERENCE_CAREFULNESS

# per-trial medians [min max] where the paper gives them; None where it gives none
EXPERIMENTS: dict[str, dict[str, dict[str, float]]] = {
    "E1": {
        "competent": {
            "carefulness_mean": 0.59,
            "approach_duration_mean_s": 7.1,
            "approach_count": 7.0,
            "avoidance_mean": 0.46,
            "follow_mean_s": 53.4,
            "robot_speed_approach_mean": 4.99,
        },
        "fixed": {
            "carefulness_mean": 0.53,
            "approach_duration_mean_s": 9.5,
            "approach_count": 26.0,
            "avoidance_mean": 0.64,
            "follow_mean_s": 3.1,
            "robot_speed_approach_mean": 7.19,
        },
    },
    "E2": {
        "competent": {
            "carefulness_mean": 0.59,
            "approach_duration_mean_s": 7.8,
            "approach_count": 14.5,
            "avoidance_mean": 0.48,
            "follow_mean_s": 24.4,
            "robot_speed_approach_mean": 4.74,
        },
        "random": {
            "carefulness_mean": 0.69,
            "approach_duration_mean_s": 9.3,
            "approach_count": 23.0,
            "avoidance_mean": 0.33,
            "follow_mean_s": 7.2,
            "robot_speed_approach_mean": 4.2,
        },
    },
}

TRIALS = {"E1": 46, "E2": 40}
CONTROL = {"E1": "fixed", "E2": "random"}

# pooled over all 86 trials
FOLLOW_FRACTION = 3.9 / 14.3  # following totalled 3.9 h of 14.3 h (27 %)
EPISODES_FIRST_3_MIN = 104 / 197  # of all follow episodes, the share that began in the first 3 minutes
DURATION_FIRST_3_MIN = 173 / 235  # of the following time, the share in episodes that began then (74 %)
FIRST_MINUTES_S = 180.0

# the competent robot's carefulness over whole pre-trials (20 fish): weights of the bins [0, .1], ... (.9, 1]
CAREFULNESS_REFERENCE = REFERENCE_CAREFULNESS

# bounds for the side-by-side comparison (issue: fitted within 25 % or 0.07 for scores, held out within 40 %
# or 0.1 for scores)
SCORES = ("carefulness_mean", "avoidance_mean")
FITTED_TOLERANCE = (0.25, 0.07)
HELD_OUT_TOLERANCE = (0.40, 0.10)


def within(key: str, simulated: float | None, paper: float, tolerance: tuple[float, float]) -> bool:
    """A simulated median within the relative tolerance of the paper's (absolute for the scores)."""
    if simulated is None:
        return False
    if key in SCORES:
        return abs(simulated - paper) <= tolerance[1]
    return abs(simulated - paper) <= tolerance[0] * abs(paper)
