"""The paper's reference figures and the paper-sized studies drawn from simulated pools
(controller/analysis/paper_reference.py, docs/method.md §9), by hand; and the fit script's table of them."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from controller.analysis.paper_reference import (
    competent_target_conflicts,
    paper_sized_check,
    study_medians,
    target_interval,
    within,
)

pytestmark = pytest.mark.slow  # runs the fit script

ROOT = Path(__file__).resolve().parents[3]


def test_within_is_relative_for_durations_and_absolute_for_scores():
    assert within("follow_mean_s", 66.0, 53.4, (0.25, 0.07))  # 12.6 <= 13.35
    assert not within("follow_mean_s", 67.0, 53.4, (0.25, 0.07))
    assert within("avoidance_mean", 0.52, 0.46, (0.25, 0.07)) and not within("avoidance_mean", 0.54, 0.46, (0.25, 0.07))
    assert not within("approach_count", None, 7.0, (0.25, 0.07))


def test_target_interval_is_what_within_accepts():
    lo, hi = target_interval("follow_mean_s", 53.4, (0.25, 0.07))
    assert (lo, hi) == pytest.approx((40.05, 66.75))  # 53.4 -+ 13.35
    assert within("follow_mean_s", hi - 1e-9, 53.4, (0.25, 0.07)) and not within("follow_mean_s", hi + 1e-6, 53.4,
                                                                                   (0.25, 0.07))
    assert target_interval("avoidance_mean", 0.48, (0.40, 0.10)) == pytest.approx((0.38, 0.58))  # absolute


def test_the_competent_robots_targets_that_cannot_both_hold():
    c = competent_target_conflicts()
    # mean follow episode: E1 53.4 -+ 25 % = 40.05-66.75, E2 24.4 -+ 40 % = 14.64-34.16: disjoint
    assert c["follow_mean_s"]["common"] is None
    assert c["follow_mean_s"]["E2"] == pytest.approx((14.64, 34.16))
    # approaches: E1 7 -+ 1.75 = 5.25-8.75, E2 14.5 -+ 5.8 = 8.7-20.3: they share 0.05 of 3.5
    assert c["approach_count"]["common"] == pytest.approx((8.7, 8.75))
    # avoidance: 0.46 -+ 0.07 and 0.48 -+ 0.1 share 0.39-0.53, more than a tenth of 0.14
    assert set(c) == {"follow_mean_s", "approach_count"}


def test_study_medians_of_two_fish_from_a_pool_of_0_and_1():
    # two fish drawn from {0, 1}: median 0 with chance 1/4, 0.5 with 1/2, 1 with 1/4
    m = study_medians([0.0, 1.0], 2, 40_000, np.random.default_rng(3))
    shares = [np.mean(m == v) for v in (0.0, 0.5, 1.0)]
    assert shares == pytest.approx([0.25, 0.5, 0.25], abs=0.01)
    # a constant pool: every study has its value
    assert np.all(study_medians([4.0, 4.0, 4.0], 23, 50, np.random.default_rng(0)) == 4.0)


def test_study_medians_refuses_an_empty_pool_or_no_fish():
    with pytest.raises(ValueError, match="need values"):
        study_medians([float("nan")], 5, 10, np.random.default_rng(0))
    with pytest.raises(ValueError, match="n_fish"):
        study_medians([1.0], 0, 10, np.random.default_rng(0))


def test_paper_sized_check_by_hand():
    # competent pool constant 50 (within 25 % of 53.4: |50 - 53.4| = 3.4 <= 13.35), control constant 20
    # (not within 25 % of 3.1); the paper's competent 53.4 lies outside a range of exactly 50, the direction
    # (competent longer) holds in every study
    c = paper_sized_check("follow_mean_s", [50.0] * 10, [20.0] * 10, 53.4, 3.1, 23, 23, (0.25, 0.07), 200)
    assert c["competent"] == {"population": 50.0, "lo": 50.0, "hi": 50.0, "plausible": False, "within": 1.0}
    assert c["control"]["within"] == 0.0 and c["direction"] == 1.0
    # the other way round: never the paper's direction
    assert paper_sized_check("follow_mean_s", [2.0] * 5, [20.0] * 5, 53.4, 3.1, 23, 23, (0.25, 0.07),
                             50)["direction"] == 0.0
    # a pool of 0..99 and 23 fish: the paper's 53.4 is inside the 90 % range, which is about the pool's
    # median 49.5 +- 1.645 SE, with the median's standard error 1 / (2 f sqrt(n)) = 1 / (2 * 0.01 * sqrt(23))
    # = 10.4 (f: the pool's density, 1 per 100): 32-67; the 95 % range +- 1.96 SE: 29-70
    w = paper_sized_check("follow_mean_s", np.arange(100.0), np.arange(100.0) / 10, 53.4, 3.1, 23, 23,
                          (0.25, 0.07), 4000, central=0.90)
    assert w["competent"]["plausible"] and 29 <= w["competent"]["lo"] <= 36 and 63 <= w["competent"]["hi"] <= 70
    assert w["competent"]["population"] == 49.5
    w95 = paper_sized_check("follow_mean_s", np.arange(100.0), np.arange(100.0) / 10, 53.4, 3.1, 23, 23,
                            (0.25, 0.07), 4000)
    assert 26 <= w95["competent"]["lo"] <= 32 and 67 <= w95["competent"]["hi"] <= 73
    assert w95["competent"]["lo"] < w["competent"]["lo"] and w95["competent"]["hi"] > w["competent"]["hi"]
    with pytest.raises(ValueError, match="central"):
        paper_sized_check("follow_mean_s", [1.0], [1.0], 53.4, 3.1, 23, 23, (0.25, 0.07), 10, central=1.0)


def test_a_constant_fixed_carefulness_counts_as_met():
    c = paper_sized_check("carefulness_mean", [0.6, 0.7], [0.528] * 3, 0.59, 0.53, 23, 23, (0.25, 0.07), 100,
                          fixed_control=True)
    assert c["control"]["within"] == 1.0 and c["control"]["plausible"] and c["direction"] is None


def test_the_fit_script_prints_paper_sized_studies():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "fit_population.py"), "--trials", "184",
                          "--experiments", "E1", "--seed", "940000", "--studies", "200"],
                         capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    rows = [ln for ln in out.stdout.splitlines() if ln.startswith("| E1 (fitted) ")]
    # competent: 6 measures; fixed: 5 (its carefulness is set, not measured)
    assert len(rows) == 11, out.stdout
    follow = next(r for r in rows if r.startswith("| E1 (fitted) competent: mean follow episode"))
    # paper, population, a 95 % range lo-hi with lo <= population <= hi, and whether the paper's 53.4 is in it
    _, _, paper_cell, pop_cell, range_cell, verdict, _ = follow.split("|")
    lo, hi = (float(x) for x in range_cell.strip().split("-"))
    assert float(paper_cell) == 53.4 and lo <= float(pop_cell) <= hi
    assert verdict.strip() == ("yes" if lo <= 53.4 <= hi else "**no**")
    # the count covers the 9 medians of experiment 1 (robot speed shown, not counted)
    count = next(ln for ln in out.stdout.splitlines() if "paper medians inside the central 95 %" in ln)
    n_inside = sum(1 for r in rows if r.rstrip().endswith("| yes |"))
    assert count.startswith(f"{n_inside} of 9 paper medians") and "of 200 paper-sized studies" in count
    directions = [ln for ln in out.stdout.splitlines() if ln.startswith("| ") and "E1 (fitted): share" in ln]
    assert len(directions) == 1
    assert any(ln.startswith("| approaches per trial | ") and ">= 0.80" in ln for ln in out.stdout.splitlines())


def test_the_fit_script_names_the_targets_one_population_cannot_meet():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "fit_population.py"), "--trials", "20",
                          "--seed", "940000", "--studies", "0"], capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("the same competent robot, two targets:")]
    assert len(lines) == 2, out.stdout
    follow = next(ln for ln in lines if "mean follow episode" in ln)
    assert "40.05-66.75 (E1, fitted) and 14.64-34.16 (E2, held out): they do not meet" in follow


def test_the_fit_script_refuses_a_negative_number_of_studies():
    out = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "fit_population.py"), "--studies", "-3"],
                         capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert out.returncode == 2 and "--studies: a number of studies, 0 or more (got -3)" in out.stderr
    assert "Traceback" not in out.stderr
