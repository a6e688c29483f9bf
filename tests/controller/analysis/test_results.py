"""An experiment's results (controller/analysis/results.py) on hand-made trial records: every statistic
equals scipy.stats computed here on the same numbers, including ties, N = 1 and all-equal values; the
left-out trials say why; the pooled figures and the carefulness distribution are hand-worked."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy import stats as sps

from controller.analysis.results import check_include, experiment_results
from controller.analysis.series import approaches_before_follow, carefulness_bin, carefulness_counts


def _series(episodes=(), starts=(), careful=(), duration=600.0):
    c = carefulness_counts(careful)
    return {"duration_s": duration, "avoidance_bin_s": 5.0, "avoidance": [0.5] * 3,
            "follow_episodes_s": [list(e) for e in episodes], "approach_starts_s": list(starts),
            "approach_robot_speed_cm_s": [10.0] * len(starts), "approach_fish_speed_cm_s": [5.0] * len(starts),
            "carefulness_counts": c, "carefulness_sum": float(sum(careful)), "carefulness_n": len(careful)}


def _record(i, mode, follow_mean, approaches, by_approach=(), size=None, status="completed", series=None, **extra):
    summary = {"duration_s": 600.0, "follow_total_s": follow_mean, "follow_mean_s": follow_mean,
               "approach_count": approaches, "follow_by_approach_s": list(by_approach), "avoidance_mean": None,
               "notes": [], **extra}
    return {"trial_id": i, "fish_tag": f"F{i}", "body_size_mm": size, "mode": mode, "status": status,
            "summary": summary, "series": series, "problem": None}


def _scipy_u(a, b):
    r = sps.mannwhitneyu(a, b, alternative="two-sided")
    pairs = np.subtract.outer(np.asarray(a, float), np.asarray(b, float))
    return float(r.statistic), float(r.pvalue), float(((pairs > 0).sum() + 0.5 * (pairs == 0).sum()) / pairs.size)


@pytest.mark.parametrize("a, b", [
    ([7, 1, 36, 7, 12], [26, 4, 39, 26, 7, 30]),  # ties within and between the groups
    ([3.0], [5.0]),  # N = 1 each
    ([2, 2, 2], [2, 2]),  # all equal
    ([1, 2, 3, 4, 5, 6, 7, 8], [3, 3, 9, 10]),
])
def test_mann_whitney_u_p_and_cles_equal_scipy(a, b):
    records = [_record(i, "competent", 0.0, v) for i, v in enumerate(a)]
    records += [_record(100 + i, "fixed", 0.0, v) for i, v in enumerate(b)]
    res = experiment_results(records, ["competent", "fixed"])
    c = res["comparison"]["approach_count"]
    u, p, cl = _scipy_u(a, b)
    assert c["U"] == u and c["P"] == pytest.approx(p, rel=1e-12) and c["CLES"] == pytest.approx(cl)
    assert c["U2"] == len(a) * len(b) - u
    assert c["CLES_larger"] == pytest.approx(max(cl, 1 - cl))
    assert c["U2"] == float(sps.mannwhitneyu(b, a, alternative="two-sided").statistic)  # the paper's U (control first)
    assert (c["N1"], c["N2"]) == (len(a), len(b))
    assert c["median_range_1"] == (float(np.median(a)), float(min(a)), float(max(a)))
    assert c["text"].startswith(f"competent: {np.median(a):.3g} [{min(a):.3g} {max(a):.3g}], fixed: ")
    assert f"N1/N2={len(a)}/{len(b)}" in c["text"] and f"U={u:g}" in c["text"]
    json.dumps(res, allow_nan=False)  # JSON-safe whatever the data


def test_paper_line_of_experiment_1_approaches():
    # the paper's medians and ranges: competent 7 [1 36], fixed 26 [4 39]
    a = [1, 7, 7, 36]
    b = [4, 26, 26, 39]
    line = experiment_results([_record(i, "competent", 0, v) for i, v in enumerate(a)]
                              + [_record(9 + i, "fixed", 0, v) for i, v in enumerate(b)],
                              ["competent", "fixed"])["comparison"]["approach_count"]["text"]
    u, p, cl = _scipy_u(a, b)
    assert line == (f"competent: 7 [1 36], fixed: 26 [4 39], N1/N2=4/4, U={u:g}, "
                    f"P={f'{p:.2g}'.lstrip('0')}, CLES={f'{cl:.2f}'.lstrip('0')}")


def test_t_per_approach_index_and_body_sizes_equal_scipy():
    comp = [[10, 0, 5], [20, 4], [30, 2, 7, 1], [0]]
    fix = [[1, 1], [2, 0, 3], [0, 5, 3]]
    sizes_c, sizes_f = [28.0, 31.0, 25.5, 30.0], [29.0, 33.0, 27.0]
    records = [_record(i, "competent", 1.0, len(v), v, sizes_c[i]) for i, v in enumerate(comp)]
    records += [_record(10 + i, "fixed", 1.0, len(v), v, sizes_f[i]) for i, v in enumerate(fix)]
    res = experiment_results(records, ["competent", "fixed"])
    rows = res["follow_by_approach_t"]
    assert [r["index"] for r in rows] == [1, 2, 3, 4]
    for row in rows:
        k = row["index"] - 1
        a = [v[k] for v in comp if len(v) > k]
        b = [v[k] for v in fix if len(v) > k]
        assert (row["N1"], row["N2"]) == (len(a), len(b))
        if len(a) >= 2 and len(b) >= 2:
            ref = sps.ttest_ind(a, b, equal_var=True)
            assert row["t"] == pytest.approx(float(ref.statistic)) and row["P"] == pytest.approx(float(ref.pvalue))
            assert row["text"].startswith(f"t_{len(a) + len(b) - 2} = {abs(float(ref.statistic)):.2f}, P")
        else:
            assert row["t"] is None and row["text"] is None  # index 4: one competent trial only
    body = res["body_size_t"]
    ref = sps.ttest_ind(sizes_c, sizes_f, equal_var=True)
    assert body["t"] == pytest.approx(float(ref.statistic)) and body["P"] == pytest.approx(float(ref.pvalue))
    assert body["df"] == 5 and body["sd_1"] == pytest.approx(float(np.std(sizes_c, ddof=1)))
    assert body["text"].startswith(f"t_5 = {abs(float(ref.statistic)):.2f}, P = ")


def test_all_equal_body_sizes_and_n1_say_what_is_missing():
    records = [_record(1, "competent", 1, 3, size=30.0), _record(2, "competent", 1, 3, size=30.0),
               _record(3, "fixed", 1, 3, size=30.0), _record(4, "fixed", 1, 3, size=30.0)]
    res = experiment_results(records, ["competent", "fixed"])
    assert res["body_size_t"]["t"] is None and "no variance" in res["body_size_t"]["text"]
    with pytest.warns(RuntimeWarning):  # scipy itself gives NaN here
        assert math.isnan(sps.ttest_ind([30.0, 30.0], [30.0, 30.0]).statistic)
    one = experiment_results(records[:1] + records[2:3], ["competent", "fixed"])
    assert "at least 2" in one["body_size_t"]["missing"]
    assert one["comparison"]["approach_count"]["P"] == pytest.approx(
        float(sps.mannwhitneyu([3], [3], alternative="two-sided").pvalue))
    assert one["comparison"]["avoidance_mean"]["missing"].startswith("no values of avoidance_mean")


def test_left_out_trials_say_why_and_include_changes_them():
    records = [_record(1, "competent", 5, 3), _record(2, "fixed", 1, 9, status="stopped"),
               _record(3, "fixed", 1, 9, status="interrupted"), _record(4, "competent", 1, 1, status="aborted"),
               {**_record(5, "fixed", 1, 1), "summary": None, "problem": "the track file is missing: tracks/x.hdf5"},
               _record(6, "competent", 1, 1, status="queued")]
    res = experiment_results(records, ["competent", "fixed"])
    assert res["N"] == {"competent": 1, "fixed": 1}
    why = {r["trial_id"]: r["reason"] for r in res["left_out"]}
    assert set(why) == {3, 4, 5}
    assert "not among the statuses analysed" in why[3] and "never" in why[4] and "missing" in why[5]
    res2 = experiment_results(records, ["competent", "fixed"], include=["completed", "stopped", "interrupted"])
    assert res2["N"]["fixed"] == 2 and 3 not in {r["trial_id"] for r in res2["left_out"]}
    with pytest.raises(ValueError, match="aborted"):
        check_include(["completed", "aborted"])
    # a set: once each, in one order (the same analysis, the same cached results)
    assert check_include(["stopped", " completed", "stopped", ""]) == ("completed", "stopped")
    assert check_include(["interrupted", "completed"]) == ("completed", "interrupted")


def test_empty_experiment_says_so():
    res = experiment_results([], ["competent", "fixed"])
    assert res["message"] == "no finished trial yet" and res["N"] == {"competent": 0, "fixed": 0}
    assert res["comparison"] == {} and res["pooled"]["following_share"] is None
    json.dumps(res, allow_nan=False)


def test_pooled_figures_hand_worked():
    # trial 1: episodes [10, 70] and [200, 230] -> 90 s, one began in the first 3 min (60 s of it)
    # trial 2: episode [100, 400] -> 300 s, began in the first 3 min
    s1 = _series([(10, 70), (200, 230)])
    s2 = _series([(100, 400)])
    records = [_record(1, "competent", 45, 2, series=s1), _record(2, "fixed", 300, 5, series=s2)]
    records[0]["summary"]["follow_total_s"] = 90.0
    records[1]["summary"]["follow_total_s"] = 300.0
    p = experiment_results(records, ["competent", "fixed"])["pooled"]
    assert p["trial_time_s"] == 1200.0 and p["following_s"] == 390.0
    assert p["following_share"] == round(390 / 1200, 4)
    assert (p["episodes"], p["episodes_first_3_min"]) == (3, 2)
    assert p["following_first_3_min_s"] == 360.0 and p["following_first_3_min_share"] == round(360 / 390, 4)


def test_carefulness_bins_and_the_pretrial_reference():
    # the bins are [0, .1], (.1, .2], ..., (.9, 1]
    assert carefulness_bin([0.0, 0.1, 0.1000001, 0.3, 0.95, 1.0]).tolist() == [0, 0, 1, 2, 9, 9]
    recs = [_record(1, "competent", 1, 1, series=_series(careful=[0.05, 0.15, 0.95, 1.0])),
            _record(2, "competent", 1, 1, series=_series(careful=[0.55, 0.55, 0.55, 0.55]))]
    res = experiment_results(recs, ["competent"], kind="pretrial")
    ref = res["reference_distribution"]
    assert ref == [0.125, 0.125, 0, 0, 0, 0.5, 0, 0, 0, 0.25]
    assert res["reference_mean"] == pytest.approx((0.05 + 0.15 + 0.95 + 1.0 + 4 * 0.55) / 8)
    assert res["comparison"] == {}  # one mode: nothing to compare


def test_approaches_needed_for_following_of_x_seconds():
    episodes = [(20.0, 30.0), (100.0, 150.0)]
    starts = [0.0, 15.0, 40.0, 90.0, 160.0]
    assert approaches_before_follow(episodes, starts, 5.0) == 2  # reached at 25 s: approaches at 0, 15
    assert approaches_before_follow(episodes, starts, 30.0) == 4  # 10 s + 20 s -> at 120 s
    assert approaches_before_follow(episodes, starts, 60.0) == 4  # exactly the total, at 150 s
    assert approaches_before_follow(episodes, starts, 61.0) is None


def test_the_series_of_a_simulated_trial_agree_with_its_summary(tmp_path):
    from controller.analysis.series import trial_series
    from controller.analysis.summary import summarise
    from controller.config import load_config
    from controller.loop import run_unpaced, simulated_trial
    from controller.tracks import read_track

    cfg = load_config(None, {"protocol": {"trial_duration_s": 120.0}})
    path = tmp_path / "t.hdf5"
    run_unpaced(simulated_trial(cfg, "competent", 3, path))
    track = read_track(path)
    s = summarise(track, cfg)
    se = trial_series(track, cfg, s)
    json.dumps(se, allow_nan=False)
    assert se["duration_s"] == s["duration_s"] == 120.0
    assert len(se["approach_starts_s"]) == s["approach_count"] == len(se["approach_robot_speed_cm_s"])
    t0 = s["left_start_box_s"]  # trial time starts when the fish left the box
    assert se["follow_episodes_s"] == [[round(a - t0, 6), round(b - t0, 6)] for a, b in s["follow_episodes"]]
    assert se["carefulness_n"] == round(120.0 / track.dt_s) == sum(se["carefulness_counts"])
    assert se["carefulness_sum"] / se["carefulness_n"] == pytest.approx(s["carefulness_mean"])
    assert len(se["avoidance"]) == math.ceil(120.0 / se["avoidance_bin_s"])
    assert np.nanmean([v for v in se["avoidance"] if v is not None]) == pytest.approx(s["avoidance_mean"], abs=1e-3)
    # the approaches before 10 s of following, from the series, equal the summary's (X = 10 s)
    assert approaches_before_follow(se["follow_episodes_s"], se["approach_starts_s"],
                                    s["follow_before_approaches_s"]) == s["approaches_before_follow"]


def test_every_figure_names_n_when_no_trial_followed():
    """Short trials often have no following at all: the figures still say how many trials each mode has."""
    from controller.analysis.figures import FIGURES, render

    records = [_record(i, mode, 0.0, 3, series=_series(starts=(5.0, 50.0, 90.0), careful=(0.5, 0.6)))
               for i, mode in enumerate(["competent", "fixed", "competent", "fixed"], start=1)]
    res = experiment_results(records, ("competent", "fixed"))
    for name in FIGURES:
        svg = render(name, records, ("competent", "fixed"), res).decode()
        assert "N=2" in svg or name == "episodes", name
