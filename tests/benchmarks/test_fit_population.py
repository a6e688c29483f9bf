"""benchmarks/fit_population.py's objectives: the issue's paper-sized criterion on experiment 1 as a search
objective (``--objective studies``), by hand on pools whose medians are known."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# the script imports its sibling fit_tables as it runs (its folder first on the path)
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))

import benchmarks.fit_population as fp  # noqa: E402
from controller.analysis import paper_reference as paper  # noqa: E402

E1 = paper.EXPERIMENTS["E1"]


def _trial(mode: str, **values) -> dict:
    t = {"mode": mode, "duration_s": 600.0, "follow_total_s": 0.27 * 600.0, "left_start_box_s": 0.0,
         "follow_episodes": [(10.0, 172.0)], "careful_hist": [int(1000 * w) for w in paper.CAREFULNESS_REFERENCE]}
    for key, _ in fp.MEASURES:
        t[key] = values.get(key, E1[mode][key])
    return t


def test_a_population_at_the_papers_medians_meets_every_study_term():
    # every trial at the paper's medians: the studies' medians are the paper's, so every median term is 0;
    # the differences have the paper's sign in every study, so every direction term is 0
    trials = [_trial("competent") for _ in range(46)] + [_trial("fixed") for _ in range(46)]
    _, parts = fp.objective_studies(trials)
    medians = {k: v for k, v in parts.items() if k.startswith(("competent.", "fixed."))}
    assert len(medians) == 9  # competent 5, fixed 4 (its carefulness is set)
    assert all(v == pytest.approx(0.0) for v in medians.values())
    assert all(parts[f"direction.{k}"] == 0.0 for k in ("follow_mean_s", "approach_count", "avoidance_mean",
                                                         "approach_duration_mean_s"))


def test_a_median_off_by_its_studies_spread_is_one_unit_and_a_reversed_difference_costs_its_share():
    # the competent approach count: half the trials 14, half 16 -> population median 15, studies' medians
    # between 14 and 16 (their 2.5 % point 14); the paper's 7 lies 8 below 15, the spread towards it is 1: 8
    # units. The fixed robot's counts all 12 (paper 26), so competent (15) > fixed (12) in every study, the
    # paper's sign is competent lower: share 0, target 0.8, (0.8 - 0) / 0.2 = 4 units.
    trials = ([_trial("competent", approach_count=14.0 + 2.0 * (i % 2)) for i in range(46)]
              + [_trial("fixed", approach_count=12.0) for _ in range(46)])
    _, parts = fp.objective_studies(trials)
    assert parts["competent.approach_count"] == pytest.approx(8.0)
    assert parts["direction.approach_count"] == pytest.approx(0.8 / fp.DIRECTION_UNIT)
    assert parts["fixed.approach_count"] == 3.0  # no spread at all and off: the capped error
