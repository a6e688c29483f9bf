"""Follow episodes (docs/method.md §8).

Raw following is ``lead AND O_t > threshold``. Gaps shorter than ``bridge_steps`` between two stretches
of following are bridged (binary closing with a flat element of ``bridge_steps``), then episodes shorter
than ``min_steps`` are dropped (binary opening with a flat element of ``min_steps``).

The borders need care. ``scipy.ndimage`` treats everything outside the array as False
(``border_value=0``): a closing would then erode stretches that touch the ends, and an opening would drop
an episode the trial cut short. docs/method.md §8 keeps episodes touching the trial's start or end, because their
true length is unknown (censored): so the mask is padded with False before the closing (no gap between
the border and an episode is ever "bridged"), and a stretch touching either end survives the opening
whatever its length.

On a 1-D mask with a flat element of L steps, that closing fills exactly the False gaps shorter than L
between two True stretches, and that opening removes exactly the True stretches shorter than L (except
those touching an end); both are computed that way, from the mask's runs, in O(T) instead of O(T L)
(``tests/controller/analysis/test_episodes_runs.py`` checks them against ``scipy.ndimage`` on random masks).
"""

from __future__ import annotations

import numpy as np


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """The True stretches of a 1-D mask as (start, end) index pairs, end exclusive."""
    m = np.asarray(mask, dtype=bool).ravel()
    if m.size == 0:
        return []
    d = np.diff(np.concatenate(([False], m, [False])).astype(np.int8))
    starts = np.flatnonzero(d == 1)
    ends = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), ends.tolist()))


def bridge_gaps(mask: np.ndarray, bridge_steps: int) -> np.ndarray:
    """Binary closing (docs/method.md §8): fill False gaps shorter than ``bridge_steps`` between two True stretches."""
    m = np.asarray(mask, dtype=bool).ravel()
    if bridge_steps <= 1 or m.size == 0:
        return m.copy()
    out = m.copy()
    stretches = runs(m)
    for (_, end), (start, _) in zip(stretches[:-1], stretches[1:]):
        if start - end < bridge_steps:  # the gap between two stretches
            out[end:start] = True
    return out


def drop_short(mask: np.ndarray, min_steps: int) -> np.ndarray:
    """Binary opening (docs/method.md §8): drop True stretches shorter than ``min_steps``, except those touching
    the first or the last sample (kept whatever their length)."""
    m = np.asarray(mask, dtype=bool).ravel()
    if min_steps <= 1 or m.size == 0:
        return m.copy()
    out = m.copy()
    for start, end in runs(m):
        if end - start < min_steps and start != 0 and end != m.size:
            out[start:end] = False
    return out


def follow_mask(lead_mask, follow_score, threshold: float, bridge_steps: int, min_steps: int) -> np.ndarray:
    """docs/method.md §8: (lead AND O > threshold), closed with ``bridge_steps``, opened with ``min_steps``."""
    lead = np.asarray(lead_mask, dtype=bool).ravel()
    o = np.asarray(follow_score, dtype=np.float64).ravel()
    if lead.shape != o.shape:
        raise ValueError(f"lead_mask and follow_score differ in length: {lead.size} and {o.size}")
    with np.errstate(invalid="ignore"):
        raw = lead & (o > threshold)  # NaN scores never count as following
    return drop_short(bridge_gaps(raw, bridge_steps), min_steps)


def follow_episodes(lead_mask, follow_score, threshold: float, bridge_steps: int,
                    min_steps: int) -> list[tuple[int, int]]:
    """docs/method.md §8 follow episodes as (start, end) step indices, end exclusive."""
    return runs(follow_mask(lead_mask, follow_score, threshold, bridge_steps, min_steps))
