"""docs/method.md §3-4: every formula against hand-worked values, and the step-wise / array-wise identity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from controller.config import CarefulnessConfig, MetricsConfig
from controller.metrics import (
    ScoreState,
    approach_speed_cm_s,
    avoidance_event,
    avoidance_update,
    carefulness_arrays,
    carefulness_integrator,
    carefulness_printed,
    carefulness_update_function,
    clip_normalise,
    follow_event,
    follow_update,
    in_interaction_zone,
    score_arrays,
)

M = MetricsConfig()
C = CarefulnessConfig()
DT = 0.04


# ---------------------------------------------------------------------------------------------- docs/method.md §3 d_t
def test_approach_speed_towards_robot():
    # f: (0,0) -> (0.2, 0.1); r_prev = (10, 0): rho = (10, 0), |rho| = 10,
    # phi . rho = 0.2*10 + 0.1*0 = 2 -> 2/10 = 0.2 cm per step -> 0.2 / 0.04 = 5 cm/s
    assert approach_speed_cm_s(0, 0, 0.2, 0.1, 10, 0, DT) == pytest.approx(5.0)


def test_approach_speed_away_and_oblique():
    # rho = (3, 4) (|rho| = 5); phi = (-0.3, -0.4): phi . rho = -0.9 - 1.6 = -2.5 -> -0.5 cm -> -12.5 cm/s
    assert approach_speed_cm_s(1, 1, 0.7, 0.6, 4, 5, DT) == pytest.approx(-12.5)
    # tangential motion: phi = (0, 1) perpendicular to rho = (10, 0) -> 0
    assert approach_speed_cm_s(0, 0, 0, 1, 10, 0, DT) == 0.0


def test_approach_speed_uses_dt():
    # same motion at 20 Hz (dt = 0.05): 0.2 cm / 0.05 s = 4 cm/s, not 5
    assert approach_speed_cm_s(0, 0, 0.2, 0.0, 10, 0, 0.05) == pytest.approx(4.0)


def test_approach_speed_zero_rho():
    # robot exactly on the fish: |rho| = 0 -> 0.0 by definition (docs/method.md §3 contract)
    assert approach_speed_cm_s(2, 3, 5, 5, 2, 3, DT) == 0.0


# ---------------------------------------------------------------------------------------------- clip bounds
@pytest.mark.parametrize(
    "x, expected",
    [
        (-5.0, 0.0),  # below v_s -> 0
        (2.5, 0.0),  # at v_s -> 0
        (6.25, 0.5),  # (6.25 - 2.5) / 7.5 = 0.5
        (10.0, 1.0),  # at v_p -> 1
        (40.0, 1.0),  # above v_p -> 1
    ],
)
def test_clip_normalise_bounds(x, expected):
    assert clip_normalise(x, 2.5, 10.0) == pytest.approx(expected)


def test_avoidance_and_follow_events():
    lo, hi = M.clip_low_cm_s, M.clip_high_cm_s
    # d = -7.5: e = (7.5 - 2.5) / 7.5 = 2/3, o = 0
    assert avoidance_event(-7.5, lo, hi) == pytest.approx(2 / 3)
    assert follow_event(-7.5, lo, hi) == 0.0
    # d = 5: o = (5 - 2.5) / 7.5 = 1/3, e = 0
    assert follow_event(5.0, lo, hi) == pytest.approx(1 / 3)
    assert avoidance_event(5.0, lo, hi) == 0.0
    # slow: |d| = 2 < v_s -> both 0; fast: |d| = 30 > v_p -> 1
    assert avoidance_event(-2.0, lo, hi) == 0.0 and follow_event(2.0, lo, hi) == 0.0
    assert avoidance_event(-30.0, lo, hi) == 1.0 and follow_event(30.0, lo, hi) == 1.0
    assert avoidance_event(0.0, lo, hi) == 0.0 and follow_event(0.0, lo, hi) == 0.0


# ---------------------------------------------------------------------------------------------- interaction zone
def test_interaction_zone_edge():
    assert in_interaction_zone(0, 0, 55.9, 0, 56.0)
    assert not in_interaction_zone(0, 0, 56.1, 0, 56.0)
    # diagonal: |(39.5, 39.5)| = 55.86 inside, |(39.7, 39.7)| = 56.14 outside
    assert in_interaction_zone(0, 0, 39.5, 39.5, 56.0)
    assert not in_interaction_zone(0, 0, 39.7, 39.7, 56.0)


@pytest.mark.parametrize("robot_x, expected", [(55.9, 0.51875), (56.1, 0.49875)])
def test_interaction_zone_in_score(robot_x, expected):
    # fish moves 0.4 cm straight away from the robot in one step: d = -0.4 / 0.04 = -10 cm/s -> e = 1.
    # At step 1 the fish is at (-0.4, 0); |f - r| = robot_x + 0.4, so place the robot 0.4 cm closer.
    # inside:  E_1 = 0.0025 * 1 * 8 * 1 + 0.9975 * 0.5 = 0.02 + 0.49875 = 0.51875
    # outside: E_1 = 0 + 0.9975 * 0.5 = 0.49875
    s = ScoreState(M, DT)
    rx = robot_x - 0.4
    s.update(0.0, 0.0, rx, 0.0)
    assert s.avoidance == 0.5 and math.isnan(s.d_cm_s)  # the first call only stores positions
    s.update(-0.4, 0.0, rx, 0.0)
    assert s.d_cm_s == pytest.approx(-10.0)
    assert s.e == pytest.approx(1.0)
    assert s.in_zone == (robot_x < 56.0)
    assert s.avoidance == pytest.approx(expected)


# ---------------------------------------------------------------------------------------------- scores
def test_avoidance_update_hand_values():
    # E = clip(0.0025 * I * 8 * e + 0.9975 * E_prev)
    assert avoidance_update(0.5, 1.0, True, 0.0025, 8.0) == pytest.approx(0.51875)
    assert avoidance_update(0.5, 0.5, True, 0.0025, 8.0) == pytest.approx(0.01 + 0.49875)
    assert avoidance_update(0.5, 1.0, False, 0.0025, 8.0) == pytest.approx(0.49875)
    # upper clip: 0.02 + 0.9975 = 1.0175 -> 1
    assert avoidance_update(1.0, 1.0, True, 0.0025, 8.0) == 1.0


def test_follow_update_hand_values():
    # o = 1: 0.005 * 2 * (1 + exp(-1/3)) * 1 + 0.995 * 0.5 = 0.01 * 1.7165313 + 0.4975 = 0.5146653
    assert follow_update(0.5, 1.0, True, 0.005, 2.0, 3.0) == pytest.approx(0.5146653, abs=1e-7)
    # o = 0.5: 0.01 * (1 + exp(-1/6)) * 0.5 + 0.4975 = 0.005 * 1.8464817 + 0.4975 = 0.5067324
    assert follow_update(0.5, 0.5, True, 0.005, 2.0, 3.0) == pytest.approx(0.5067324, abs=1e-7)
    # o = 0 -> pure decay 0.4975; outside the zone likewise
    assert follow_update(0.5, 0.0, True, 0.005, 2.0, 3.0) == pytest.approx(0.4975)
    assert follow_update(0.5, 1.0, False, 0.005, 2.0, 3.0) == pytest.approx(0.4975)
    # upper clip: 0.0171653 + 0.995 -> 1
    assert follow_update(1.0, 1.0, True, 0.005, 2.0, 3.0) == 1.0


def test_score_state_follow_sequence():
    # robot fixed at (20, 0); fish swims towards it at 10 cm/s (0.4 cm per step): o = 1 each step
    # O_1 = 0.5146653, O_2 = 0.0171653 + 0.995 * 0.5146653 = 0.5292573
    s = ScoreState(M, DT)
    for k in range(3):
        s.update(0.4 * k, 0.0, 20.0, 0.0)
    assert s.o == pytest.approx(1.0)
    assert s.follow == pytest.approx(0.5292573, abs=1e-7)
    assert s.avoidance == pytest.approx(0.5 * 0.9975**2)  # e = 0 twice: pure decay


def test_score_state_lost_sample_holds_and_reprimes():
    s = ScoreState(M, DT)
    s.update(0.0, 0.0, 20.0, 0.0)
    s.update(-0.4, 0.0, 20.0, 0.0)  # e = 1 -> E_1 = 0.0025 * 8 + 0.9975 * 0.5 = 0.51875
    e1 = s.avoidance
    assert e1 == pytest.approx(0.51875)
    s.update(float("nan"), 0.0, 20.0, 0.0)  # lost: held, d NaN
    assert s.avoidance == e1 and math.isnan(s.d_cm_s) and not s.updated
    s.update(-10.0, 0.0, 20.0, 0.0)  # first valid after the gap: only stores (no 10 cm jump counted)
    assert s.avoidance == e1 and math.isnan(s.d_cm_s)
    s.update(-10.0, 0.0, 20.0, 0.0)  # still fish: d = 0, e = 0 -> decay 0.9975 * 0.51875
    assert s.d_cm_s == 0.0 and s.avoidance == pytest.approx(0.9975 * 0.51875)


# ---------------------------------------------------------------------------------------------- docs/method.md §4
def test_carefulness_integrator_hand_values():
    # a = 0.5 + 0.075 * (1 - 0.5) * 0.04 = 0.5 + 0.0015 = 0.5015; inverse: 0.4985
    assert carefulness_integrator(0.5, 1.0, 0.075, 0.5, DT) == pytest.approx(0.5015)
    assert carefulness_integrator(0.5, 1.0, 0.075, 0.5, DT, sign=-1.0) == pytest.approx(0.4985)
    assert carefulness_integrator(0.5, 0.0, 0.075, 0.5, DT) == pytest.approx(0.4985)
    assert carefulness_integrator(0.5, 0.5, 0.075, 0.5, DT) == 0.5  # at the baseline: no change
    # clips: 1 + 0.0015 -> 1, 0 - 0.0015 -> 0
    assert carefulness_integrator(1.0, 1.0, 0.075, 0.5, DT) == 1.0
    assert carefulness_integrator(0.0, 0.0, 0.075, 0.5, DT) == 0.0


def test_carefulness_printed_hand_values():
    # (1 - 0.075) * 0.5 + 0.075 * 0.5 * 0.04 = 0.4625 + 0.0015 = 0.464
    assert carefulness_printed(0.5, 1.0, 0.075, 0.5, DT) == pytest.approx(0.464)
    # inverse: 0.4625 - 0.0015 = 0.461
    assert carefulness_printed(0.5, 1.0, 0.075, 0.5, DT, sign=-1.0) == pytest.approx(0.461)


def test_printed_form_collapses_integrator_does_not():
    # Maximal avoidance all along (E = 1). Printed: a_t = 0.925 a + 0.0015, fixed point 0.0015 / 0.075 = 0.02;
    # after 5 s (125 steps) a - 0.02 = 0.48 * 0.925^125 = 0.48 * 5.9e-5 ~ 3e-5.
    # Integrator: +0.0015 per step -> 0.5 + 125 * 0.0015 = 0.6875.
    a_p = a_i = 0.5
    for _ in range(125):
        a_p = carefulness_printed(a_p, 1.0, C.eta, C.baseline, DT)
        a_i = carefulness_integrator(a_i, 1.0, C.eta, C.baseline, DT)
    assert a_p == pytest.approx(0.02, abs=1e-3)
    assert a_i == pytest.approx(0.6875)
    # Within seconds: after 3 s (75 steps) the printed form is already below 0.025 (0.02 + 0.48 * 0.925^75 = 0.0214)
    a_p = 0.5
    for _ in range(75):
        a_p = carefulness_printed(a_p, 1.0, C.eta, C.baseline, DT)
    assert 0.02 < a_p < 0.025


def test_carefulness_update_function_selects_form():
    assert carefulness_update_function("integrator") is carefulness_integrator
    assert carefulness_update_function("printed") is carefulness_printed
    with pytest.raises(ValueError):
        carefulness_update_function("other")


# ---------------------------------------------------------------------------------------------- identity
def _path(seed: int, n: int, nan_rows: bool = True) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    f = np.cumsum(rng.normal(0, 0.4, (n, 2)), axis=0)
    r = np.cumsum(rng.normal(0, 0.6, (n, 2)), axis=0) + [15.0, 0.0]
    # occasionally exactly coincident positions (|rho| = 0) and far-apart ones (outside the zone)
    r[n // 3] = f[n // 3]
    r[n // 2 : n // 2 + 30] += 80.0
    if nan_rows:
        f[0] = np.nan  # the very first sample lost
        f[10:14] = np.nan
        r[200, 1] = np.nan
        f[-1] = np.nan
        f[500:503, 0] = np.nan
    return f, r


def _step_through(f, r, dt):
    s = ScoreState(M, dt)
    keys = {"approach_speed_cm_s": "d_cm_s", "e": "e", "o": "o", "in_zone": "in_zone", "avoidance": "avoidance",
            "follow": "follow", "updated": "updated"}
    out = {k: [] for k in keys}
    for t in range(f.shape[0]):
        s.update(float(f[t, 0]), float(f[t, 1]), float(r[t, 0]), float(r[t, 1]))
        for k, attr in keys.items():
            out[k].append(getattr(s, attr))
    return {k: np.array(v) for k, v in out.items()}


@pytest.mark.parametrize("seed, dt", [(1, 0.04), (2, 0.05), (3, 0.04)])
def test_step_and_array_identical(seed, dt):
    f, r = _path(seed, 3000)
    arr = score_arrays(f, r, M, dt)
    step = _step_through(f, r, dt)
    for k in ("approach_speed_cm_s", "e", "o", "avoidance", "follow"):
        assert np.array_equal(arr[k], step[k], equal_nan=True), k  # ==, not isclose
    assert np.array_equal(arr["in_zone"], step["in_zone"].astype(bool))
    assert np.array_equal(arr["updated"], step["updated"].astype(bool))
    # the path exercised the interesting cases
    assert np.isnan(arr["approach_speed_cm_s"]).sum() >= 10
    assert (~arr["in_zone"][1500:1530]).all()
    assert arr["avoidance"][-1] != 0.5 and arr["follow"][-1] != 0.5
    # NaN rows hold the scores
    assert arr["avoidance"][11] == arr["avoidance"][9]


def test_inlined_loops_equal_the_formula_functions():
    # ScoreState.update and score_arrays inline the formula functions for speed; chaining the functions
    # themselves must give the very same numbers (==)
    f, r = _path(4, 1500)
    arr = score_arrays(f, r, M, DT)
    lo, hi = M.clip_low_cm_s, M.clip_high_cm_s
    E, O = M.avoidance_initial, M.follow_initial
    for t in range(1, f.shape[0]):
        if not arr["updated"][t]:
            assert arr["avoidance"][t] == E and arr["follow"][t] == O
            continue
        d = approach_speed_cm_s(f[t - 1, 0], f[t - 1, 1], f[t, 0], f[t, 1], r[t - 1, 0], r[t - 1, 1], DT)
        iz = in_interaction_zone(f[t, 0], f[t, 1], r[t, 0], r[t, 1], M.interaction_zone_cm)
        E = avoidance_update(E, avoidance_event(d, lo, hi), iz, M.avoidance_beta, M.avoidance_scale)
        O = follow_update(O, follow_event(d, lo, hi), iz, M.follow_beta, M.follow_scale, M.follow_decay)
        assert arr["approach_speed_cm_s"][t] == d and arr["in_zone"][t] == iz
        assert arr["avoidance"][t] == E and arr["follow"][t] == O


@pytest.mark.parametrize("form", ["integrator", "printed"])
@pytest.mark.parametrize("inverse", [False, True])
def test_carefulness_step_and_array_identical(form, inverse):
    cfg = CarefulnessConfig(form=form)
    f, r = _path(7, 2000)
    arr = score_arrays(f, r, M, DT)
    a_arr = carefulness_arrays(arr["avoidance"], arr["updated"], cfg, DT, inverse=inverse)
    upd = carefulness_update_function(form)
    s = ScoreState(M, DT)
    a = cfg.initial
    a_step = []
    for t in range(f.shape[0]):
        s.update(float(f[t, 0]), float(f[t, 1]), float(r[t, 0]), float(r[t, 1]))
        if s.updated:
            a = upd(a, s.avoidance, cfg.eta, cfg.baseline, DT, -1.0 if inverse else 1.0)
        a_step.append(a)
    assert np.array_equal(a_arr, np.array(a_step))
    assert a_arr[-1] != cfg.initial


def test_score_arrays_rejects_bad_shapes():
    with pytest.raises(ValueError, match=r"\(T, 2\)"):
        score_arrays(np.zeros((5, 3)), np.zeros((5, 3)), M, DT)
    with pytest.raises(ValueError):
        score_arrays(np.zeros((5, 2)), np.zeros((4, 2)), M, DT)


# ---------------------------------------------------------------------------------------------- properties
coords = arrays(np.float64, st.tuples(st.integers(2, 60), st.just(2)),
                elements=st.one_of(st.floats(-60, 60), st.just(float("nan"))))


@settings(max_examples=150, deadline=None)
@given(coords, coords, st.sampled_from([0.04, 0.05, 0.01]))
def test_scores_stay_in_unit_interval(f, r, dt):
    n = min(f.shape[0], r.shape[0])
    f, r = f[:n], r[:n]
    arr = score_arrays(f, r, M, dt)
    for k in ("avoidance", "follow"):
        assert ((arr[k] >= 0.0) & (arr[k] <= 1.0)).all()
    for k in ("e", "o"):
        v = arr[k][~np.isnan(arr[k])]
        assert ((v >= 0.0) & (v <= 1.0)).all()
    a = carefulness_arrays(arr["avoidance"], arr["updated"], C, dt)
    assert ((a >= 0.0) & (a <= 1.0)).all()


@settings(max_examples=100, deadline=None)
@given(st.floats(-1e3, 1e3), st.floats(0, 1), st.floats(0, 1), st.booleans())
def test_carefulness_stays_in_unit_interval(a0_raw, avoidance, scale, inverse):
    a = min(max(a0_raw, 0.0), 1.0)
    for _ in range(50):
        a = carefulness_integrator(a, avoidance, C.eta * (1 + 100 * scale), C.baseline, DT, -1.0 if inverse else 1.0)
        assert 0.0 <= a <= 1.0
