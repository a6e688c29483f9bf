"""Follow episodes (docs/method.md §8) on built masks."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from controller.analysis.episodes import bridge_gaps, drop_short, follow_episodes, follow_mask, runs

B = M = 200  # docs/method.md §8 defaults: bridge gaps < 200 steps, drop episodes < 200 steps


def _mask(n: int, *stretches: tuple[int, int]) -> np.ndarray:
    m = np.zeros(n, bool)
    for a, b in stretches:
        m[a:b] = True
    return m


def _episodes(mask: np.ndarray) -> list[tuple[int, int]]:
    return follow_episodes(mask, np.ones(mask.size), 0.4, B, M)


def test_runs():
    assert runs(_mask(10, (0, 2), (5, 6), (9, 10))) == [(0, 2), (5, 6), (9, 10)]
    assert runs(np.zeros(0, bool)) == [] and runs(np.zeros(4, bool)) == []


def test_gap_of_199_is_bridged_gap_of_200_is_not():
    # 300 on, 199 off, 300 on -> one episode of 799 steps
    assert _episodes(_mask(2000, (100, 400), (599, 899))) == [(100, 899)]
    # 300 on, 200 off, 300 on -> two episodes
    assert _episodes(_mask(2000, (100, 400), (600, 900))) == [(100, 400), (600, 900)]


def test_short_episodes_dropped_after_bridging():
    # 199 steps alone: dropped; 200 steps: kept
    assert _episodes(_mask(2000, (500, 699))) == []
    assert _episodes(_mask(2000, (500, 700))) == [(500, 700)]
    # two stretches of 150 with a gap of 50 become one of 350: kept (bridging comes first)
    assert _episodes(_mask(2000, (500, 650), (700, 850))) == [(500, 850)]
    # many short bursts with short gaps: one long episode
    bursts = [(1000 + 20 * k, 1010 + 20 * k) for k in range(30)]
    assert _episodes(_mask(3000, *bursts)) == [(1000, 1590)]


def test_episodes_touching_start_or_end_are_kept():
    # a short stretch at the very start and one at the very end survive (censored by the trial)
    assert _episodes(_mask(2000, (0, 50), (1950, 2000))) == [(0, 50), (1950, 2000)]
    # long ones keep their full length up to the border (no erosion by ndimage's border_value=0)
    assert _episodes(_mask(2000, (0, 600), (1400, 2000))) == [(0, 600), (1400, 2000)]
    # the gap between the border and an episode is never "bridged"
    assert _episodes(_mask(2000, (10, 400))) == [(10, 400)]
    assert _episodes(_mask(2000, (1500, 1990))) == [(1500, 1990)]
    # and a short one one step away from the border is dropped
    assert _episodes(_mask(2000, (1, 50))) == []
    # the whole trial following
    assert _episodes(np.ones(500, bool)) == [(0, 500)]


def test_lead_and_threshold_make_the_raw_mask():
    n = 1000
    lead = _mask(n, (0, 1000))
    o = np.full(n, 0.3)
    o[100:400] = 0.41
    o[250] = 0.4  # not > 0.4: a one-step gap, bridged
    o[300] = np.nan  # a lost sample never counts as following, but is bridged too
    assert follow_episodes(lead, o, 0.4, B, M) == [(100, 400)]
    lead[200:230] = False  # approach inside: a gap of 30, bridged
    assert follow_episodes(lead, o, 0.4, B, M) == [(100, 400)]
    lead[150:400] = False  # only 50 steps of lead with O > 0.4 remain: dropped
    assert follow_episodes(lead, o, 0.4, B, M) == []


def test_zero_parameters_switch_the_steps_off():
    m = _mask(20, (2, 3), (5, 6))
    assert runs(bridge_gaps(m, 0)) == [(2, 3), (5, 6)]
    assert runs(drop_short(m, 0)) == [(2, 3), (5, 6)]
    assert runs(follow_mask(m, np.ones(20), 0.4, 3, 0)) == [(2, 6)]


def _reference(mask: np.ndarray, bridge: int, min_len: int) -> list[tuple[int, int]]:
    """The docs/method.md §8 rule written with runs: fill inner gaps < bridge, drop inner runs < min_len."""
    r = runs(mask)
    merged: list[list[int]] = []
    for a, b in r:
        if merged and a - merged[-1][1] < bridge:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    n = mask.size
    return [(a, b) for a, b in merged if b - a >= min_len or a == 0 or b == n]


@settings(max_examples=200, deadline=None)
@given(st.lists(st.integers(1, 40), min_size=1, max_size=30), st.booleans(),
       st.integers(0, 12), st.integers(0, 12))
def test_matches_the_run_rule(lengths, first_on, bridge, min_len):
    parts, on = [], first_on
    for k in lengths:
        parts.append(np.full(k, on))
        on = not on
    mask = np.concatenate(parts)
    got = follow_episodes(mask, np.ones(mask.size), 0.4, bridge, min_len)
    assert got == _reference(mask, max(bridge, 1), max(min_len, 1))
