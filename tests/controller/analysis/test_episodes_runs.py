"""The follow-episode rules (controller/analysis/episodes.py) computed from runs equal scipy.ndimage's
binary closing (padded with False) and opening (border stretches kept), docs/method.md §8, on random masks."""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from controller.analysis.episodes import bridge_gaps, drop_short, runs


def closing_padded(m, L):
    if L <= 1 or m.size == 0:
        return m.copy()
    pad = L + 1
    padded = np.concatenate((np.zeros(pad, bool), m, np.zeros(pad, bool)))
    return ndimage.binary_closing(padded, structure=np.ones(L, dtype=bool))[pad:-pad]


def opening_keep_borders(m, L):
    if L <= 1 or m.size == 0:
        return m.copy()
    opened = ndimage.binary_opening(m, structure=np.ones(L, dtype=bool))
    for start, end in runs(m):
        if start == 0 or end == m.size:
            opened[start:end] = True
    return opened


def random_mask(rng, n):
    p, sticky = rng.uniform(0.05, 0.95), rng.uniform(0.0, 0.97)
    m = np.zeros(n, bool)
    s = rng.random() < p
    for i in range(n):
        if rng.random() > sticky:
            s = rng.random() < p
        m[i] = s
    return m


def test_runs_equal_morphology_on_random_masks():
    rng = np.random.default_rng(11)
    for _ in range(1500):
        m = random_mask(rng, int(rng.integers(0, 300)))
        L = int(rng.integers(1, 40))
        assert np.array_equal(bridge_gaps(m, L), closing_padded(m, L)), (m.tolist(), L)
        assert np.array_equal(drop_short(m, L), opening_keep_borders(m, L)), (m.tolist(), L)


def test_by_hand():
    m = np.array([0, 1, 1, 0, 0, 1, 0, 0, 0, 1, 1, 1, 0], bool)
    # gaps of 2 and 3 between stretches; L = 3 bridges the 2-gap only
    assert bridge_gaps(m, 3).astype(int).tolist() == [0, 1, 1, 1, 1, 1, 0, 0, 0, 1, 1, 1, 0]
    # stretches of 2, 1, 3 (none at a border): L = 3 keeps only the last
    assert drop_short(m, 3).astype(int).tolist() == [0] * 9 + [1, 1, 1, 0]
    # a short stretch at the start is censored, so kept
    assert drop_short(np.array([1, 0, 1, 1, 1, 0], bool), 3).astype(int).tolist() == [1, 0, 1, 1, 1, 0]
