"""Statistics between treatments (docs/method.md §8) with hand-worked values."""

from __future__ import annotations

import math

import pytest

from controller.analysis.stats import (
    cles,
    compare_treatments,
    format_mann_whitney,
    mann_whitney,
    median_range,
    t_per_approach_index,
    unpaired_t,
)


def test_u_and_cles_with_a_tie():
    # x1 = [1, 2, 3], x2 = [2, 4]; the 6 pairs (x1, x2):
    #   (1,2) <  (1,4) <  (2,2) =  (2,4) <  (3,2) >  (3,4) <
    # one greater, one tie -> U1 = 1 + 0.5 = 1.5, U2 = 6 - 1.5 = 4.5, CLES = 1.5 / 6 = 0.25
    r = mann_whitney([1, 2, 3], [2, 4])
    assert r["U"] == 1.5 and r["U2"] == 4.5 and r["CLES"] == 0.25
    assert r["N1"] == 3 and r["N2"] == 2
    assert r["median_range_1"] == (2.0, 1.0, 3.0) and r["median_range_2"] == (3.0, 2.0, 4.0)
    assert 0 < r["P"] <= 1
    assert cles([2, 4], [1, 2, 3]) == 0.75  # the other way round: 1 - 0.25


def test_exact_p_without_ties():
    # x1 = [1, 2], x2 = [3, 4, 5]: every x1 below every x2 -> U1 = 0, CLES = 0.
    # Exact null distribution: all C(5, 2) = 10 rank sets for x1 are equally likely; U1 = 0 only for
    # ranks {1, 2}, so P(U1 <= 0) = 1/10 and the two-sided P = 2/10 = 0.2.
    r = mann_whitney([1, 2], [3, 4, 5])
    assert r["U"] == 0.0 and r["CLES"] == 0.0 and r["P"] == pytest.approx(0.2)


def test_none_and_nan_are_left_out():
    r = mann_whitney([1, None, 2, float("nan")], [3, 4, 5, None])
    assert r["N1"] == 2 and r["N2"] == 3 and r["U"] == 0.0
    assert median_range([]) is None
    with pytest.raises(ValueError):
        mann_whitney([None], [1, 2])


def test_paper_style_line():
    line = format_mann_whitney(mann_whitney([1, 2, 3], [2, 4]), ("competent", "fixed"))
    assert line.startswith("competent: 2 [1 3], fixed: 3 [2 4], N1/N2=3/2, U=1.5, P=")
    assert line.endswith("CLES=.25")


def test_unpaired_t_hand_worked():
    # x1 = [1, 2, 3], x2 = [4, 5, 6]: means 2 and 5, sample variances 1 and 1, pooled s^2 = 1,
    # SE = sqrt(1/3 + 1/3) = 0.81650, t = (2 - 5) / 0.81650 = -3.6742 with df = 4;
    # two-sided P for |t| = 3.674 at df 4 is 0.0213 (t table: t_0.975,4 = 2.776, t_0.99,4 = 3.747).
    r = unpaired_t([1, 2, 3], [4, 5, 6])
    assert r["t"] == pytest.approx(-3 / math.sqrt(2 / 3)) and r["df"] == 4
    assert r["P"] == pytest.approx(0.0213, abs=2e-4)
    assert r["mean_1"] == 2.0 and r["mean_2"] == 5.0


def test_t_per_approach_index():
    a = [[10.0, 1.0, 0.0], [12.0, 3.0], [14.0]]
    b = [[1.0, 1.0], [3.0, 3.0, 5.0], [5.0, 2.0, 7.0, 9.0]]
    rows = t_per_approach_index(a, b)
    assert [r["index"] for r in rows] == [1, 2, 3, 4]
    # index 1: [10, 12, 14] vs [1, 3, 5]: means 12 and 3, variances 4 and 4 -> t = 9 / sqrt(4/3 + 4/3) = 5.511
    assert rows[0]["t"] == pytest.approx(9 / math.sqrt(8 / 3)) and (rows[0]["N1"], rows[0]["N2"]) == (3, 3)
    # index 2: [1, 3] vs [1, 3, 2] -> t = 0 (same means)
    assert rows[1]["t"] == pytest.approx(0.0) and rows[1]["P"] == pytest.approx(1.0)
    # index 3: only one value in group 1 -> no test
    assert rows[2]["N1"] == 1 and rows[2]["t"] is None
    assert rows[3]["N1"] == 0 and rows[3]["mean_1"] is None
    assert len(t_per_approach_index(a, b, max_index=2)) == 2


def test_compare_treatments_by_summary_key():
    s1 = [{"approach_count": 7, "carefulness_mean": None}, {"approach_count": 5, "carefulness_mean": None}]
    s2 = [{"approach_count": 26, "carefulness_mean": 0.5}, {"approach_count": 30, "carefulness_mean": 0.6}]
    out = compare_treatments(s1, s2, keys=("approach_count", "carefulness_mean"))
    assert out["approach_count"]["CLES"] == 0.0 and out["approach_count"]["U"] == 0.0
    assert out["carefulness_mean"] is None


def _trial(path, n_approaches: int):
    """A trial of n approach phases of 1 s, each followed by 9 s of lead with O = 0.2 (no following)."""
    from controller.trial_log import Phase, Stage, StepRow
    from controller.tracks import TrackWriter
    from controller.world import Pose

    w = TrackWriter(path, fish_names=["fish_1"], robot_name="robot_1", dt_s=0.04, attrs={"mode": "x"})
    for i in range(250 * n_approaches):
        phase = Phase.APPROACH if i % 250 < 25 else Phase.LEAD
        w.append(StepRow(i, i * 0.04, Stage.TRIAL, phase, [Pose(0, 0, 0)], Pose(5, 0, 0), None,
                            0.5, 0.5, 0.2))
    w.close()
    return str(path)


def test_stats_command(tmp_path):
    import json
    import subprocess
    import sys

    a = [_trial(tmp_path / f"a{k}.hdf5", k) for k in (1, 2)]
    b = [_trial(tmp_path / f"b{k}.hdf5", k) for k in (3, 4)]
    r = subprocess.run([sys.executable, "-m", "server.cli", "stats", *a, "--against", *b, "--json",
                        "--body-sizes", "20,22", "--against-body-sizes", "23,25"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    # approach counts [1, 2] vs [3, 4]: every pair lower -> U1 = 0, CLES = 0; exact P = 2 / C(4, 2) = 1/3
    ac = out["comparison"]["approach_count"]
    assert ac["U"] == 0.0 and ac["CLES"] == 0.0 and ac["P"] == pytest.approx(1 / 3)
    assert out["comparison"]["approaches_before_follow"] is None  # nobody followed
    # body sizes [20, 22] vs [23, 25]: means 21, 24, variances 2, 2 -> t = -3 / sqrt(2/2 + 2/2) = -2.1213
    assert out["body_sizes_t"]["t"] == pytest.approx(-3 / math.sqrt(2)) and out["body_sizes_t"]["df"] == 2
    assert [row["N2"] for row in out["follow_by_approach_t"]] == [2, 2, 2, 1]
    r = subprocess.run([sys.executable, "-m", "server.cli", "stats", a[0], "--against", str(tmp_path / "no.hdf5")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "no such file" in r.stderr and len(r.stderr.strip().splitlines()) == 1
