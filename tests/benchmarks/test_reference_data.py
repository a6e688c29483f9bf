"""The compact reference of the real tracks (tests/support/data/*.json, made by benchmarks/make_reference.py).

Without the real files (a plain clone, or TANKSIDE_NO_SHARED_DATA=1) the reference is checked against the
figures docs/method.md §11 quotes; with them, both references are recomputed from the files and must equal
the stored ones, so a reference that no longer matches what the analysis measures fails here.
"""

from __future__ import annotations

import pytest

from benchmarks.make_reference import live_pairs_reference as compute_live_pairs
from benchmarks.make_reference import robot_trial_reference as compute_robot_trial
from tests.support.reference_data import live_pairs_reference, real_data, robot_trial_reference


def test_live_pairs_reference_has_the_documented_figures():
    ref = live_pairs_reference()
    assert len(ref["files"]) == 8 and ref["rate_hz"] == 25.0
    q = ref["quantities"]
    # docs/method.md §11 (one decimal): speed median 6.9 (0.8-13.2), wall distance 12.3 (3.8-27.1), heading -6.9..6.5 deg
    assert (q["speed"]["median"], q["speed"]["p10"], q["speed"]["p90"]) == pytest.approx((6.9, 0.8, 13.2), abs=0.06)
    assert (q["wall_distance"]["median"], q["wall_distance"]["p10"], q["wall_distance"]["p90"]) == pytest.approx(
        (12.3, 3.8, 27.1), abs=0.06)
    assert (q["heading_change"]["p10"], q["heading_change"]["p90"]) == pytest.approx((-6.9, 6.5), abs=0.06)
    for k, d in q.items():
        assert len(d["quantiles"]) == 500 and d["quantiles"] == sorted(d["quantiles"]), k
        assert d["quantile_error"] < 0.1, k


def _same(stored, fresh, path="") -> None:
    if isinstance(fresh, dict):
        assert set(stored) == set(fresh), path
        for k in fresh:
            _same(stored[k], fresh[k], f"{path}.{k}")
    elif isinstance(fresh, list):
        assert len(stored) == len(fresh), path
        for i, (a, b) in enumerate(zip(stored, fresh)):
            _same(a, b, f"{path}[{i}]")
    elif isinstance(fresh, float):
        assert stored == pytest.approx(fresh, rel=1e-4, abs=1e-9), path
    else:
        assert stored == fresh, path


def test_stored_references_match_the_real_files():
    pairs, trials = real_data("live-pairs"), real_data("robot-trials")
    if not pairs or not trials:
        pytest.skip("the real tracks are not next to the checkout (see tests/support/reference_data.py)")
    _same(live_pairs_reference(), compute_live_pairs(pairs))
    _same(robot_trial_reference(), compute_robot_trial(trials[0]))
