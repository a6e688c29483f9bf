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

from collections.abc import Sequence

import numpy as np

from controller.config import REFERENCE_CAREFULNESS
from controller.modes import Mode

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
CONTROL = {"E1": Mode.FIXED, "E2": Mode.RANDOM}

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


def constant_by_design(key: str, mode: str) -> bool:
    """The fixed robot's carefulness is 0.528 in every approach (docs/method.md §4): nothing to fit or test."""
    return key == "carefulness_mean" and mode == Mode.FIXED


def target_half_width(key: str, paper: float, tolerance: tuple[float, float]) -> float:
    """How far a simulated median may lie from the paper's ``paper``: the relative tolerance times the paper's
    value, or the absolute one for the scores."""
    return tolerance[1] if key in SCORES else tolerance[0] * abs(paper)


def within(key: str, simulated: float | None, paper: float, tolerance: tuple[float, float]) -> bool:
    """A simulated median within the relative tolerance of the paper's (absolute for the scores)."""
    if simulated is None:
        return False
    return abs(simulated - paper) <= target_half_width(key, paper, tolerance)


def target_interval(key: str, paper: float, tolerance: tuple[float, float]) -> tuple[float, float]:
    """The closed interval of simulated medians that :func:`within` accepts for the paper's ``paper``."""
    half = target_half_width(key, paper, tolerance)
    return paper - half, paper + half


def competent_target_conflicts() -> dict[str, dict]:
    """The competent robot's measures whose fitted (E1) and held-out (E2) targets cannot both hold in expectation.

    Both experiments ran the same competent robot (docs/method.md §4) on female guppies caught at random from
    the lab's holding tank (the paper's methods), so one simulated population has one expected median of each
    measure for the competent robot. Where the interval E1's target accepts (fitted tolerance) and the interval
    E2's accepts (held-out tolerance) do not meet, no population meets both but by the scatter of a study of
    the paper's size. Returns, per such key
    (in the order of the paper's table), both intervals and their common part (None when they are disjoint).
    The measures whose common part is narrower than a tenth of the narrower interval are reported as well."""
    out: dict[str, dict] = {}
    for key, e1 in EXPERIMENTS["E1"][Mode.COMPETENT].items():
        e2 = EXPERIMENTS["E2"][Mode.COMPETENT][key]
        a = target_interval(key, e1, FITTED_TOLERANCE)
        b = target_interval(key, e2, HELD_OUT_TOLERANCE)
        lo, hi = max(a[0], b[0]), min(a[1], b[1])
        common = (lo, hi) if lo <= hi else None
        narrow = min(a[1] - a[0], b[1] - b[0])
        if common is None or common[1] - common[0] < 0.1 * narrow:
            out[key] = {"E1": a, "E2": b, "common": common}
    return out


def study_medians(values: Sequence[float], n_fish: int, replicates: int, rng: np.random.Generator) -> np.ndarray:
    """The medians of ``replicates`` studies of ``n_fish`` fish each, drawn with replacement from ``values`` (one
    per-trial value per simulated fish): how far the median of a study of the paper's size scatters about the
    model's own (docs/method.md §9: the paper's medians come from 20-23 fish per mode)."""
    v = np.asarray(values, dtype=np.float64)
    v = v[np.isfinite(v)]
    if v.size == 0 or n_fish < 1 or replicates < 1:
        raise ValueError(f"need values, n_fish >= 1 and replicates >= 1 (got {v.size} values, n_fish={n_fish}, "
                         f"replicates={replicates})")
    return np.median(v[rng.integers(0, v.size, size=(replicates, n_fish))], axis=1)


def paper_sized_check(key: str, competent: Sequence[float], control: Sequence[float], paper_competent: float,
                      paper_control: float, n_competent: int, n_control: int, tolerance: tuple[float, float],
                      replicates: int = 1000, seed: int = 0, fixed_control: bool = False,
                      central: float = 0.95) -> dict:
    """One measure of one experiment, from pools of simulated per-trial values: ``replicates`` studies of the
    paper's size (``n_competent`` and ``n_control`` fish) drawn from the pools, and for each mode the
    population's own median (``population``: over the whole pool), the bounds ``lo`` and ``hi`` of the central
    ``central`` share of the studies' medians (0.95: their 2.5 and 97.5 % points), whether the paper's median
    lies between them (``plausible``: the paper's figure could be a study of this model), and the share of
    studies whose median is within ``tolerance`` of the paper's (``within``); ``direction``: the share of
    studies whose competent-vs-control difference of the medians has the paper's sign. ``fixed_control``: the
    control's value is constant by design (the fixed robot's carefulness), counted as within and plausible."""
    if not 0.0 < central < 1.0:
        raise ValueError(f"central: a share of the studies strictly between 0 and 1 (got {central})")
    tail = 50.0 * (1.0 - central)
    rng = np.random.default_rng(np.random.SeedSequence([seed, 0x5354554459]))
    out: dict = {}
    meds = {}
    for mode, pool, ref, n in ((Mode.COMPETENT, competent, paper_competent, n_competent),
                               ("control", control, paper_control, n_control)):
        m = study_medians(pool, n, replicates, rng)
        meds[mode] = m
        lo, hi = (float(x) for x in np.percentile(m, [tail, 100.0 - tail]))
        constant = mode == "control" and fixed_control
        ok = np.abs(m - ref) <= target_half_width(key, ref, tolerance)  # within(), for every study at once
        v = np.asarray(pool, dtype=np.float64)
        out[mode] = {"population": float(np.median(v[np.isfinite(v)])), "lo": lo, "hi": hi,
                     "plausible": constant or lo <= ref <= hi, "within": 1.0 if constant else float(ok.mean())}
    sign = np.sign(paper_competent - paper_control)
    out["direction"] = (None if fixed_control or sign == 0
                        else float(np.mean(np.sign(meds[Mode.COMPETENT] - meds["control"]) == sign)))
    return out
