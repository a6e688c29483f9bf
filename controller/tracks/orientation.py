"""A track's stored orientations checked against its motion (docs/track-format.md "Orientations"): some
files from elsewhere store the heading flipped in y (sin negated) against the direction the animal moves.
Pure: arrays in, a verdict and the headings to draw out."""

from __future__ import annotations

import numpy as np

MIN_STEP_CM = 0.3  # steps shorter than this say nothing about the direction of motion
AGREE = 0.5  # mean cosine between orientation and motion above which the two agree


def motion_directions(positions: np.ndarray, min_step_cm: float = MIN_STEP_CM) -> np.ndarray:
    """(T, 2) unit vectors of the motion from each sample to the next (NaN where the step is short or lost)."""
    p = np.asarray(positions, dtype=np.float64)
    d = np.full_like(p, np.nan)
    if len(p) < 2:
        return d
    step = p[1:] - p[:-1]
    n = np.hypot(step[:, 0], step[:, 1])
    ok = np.isfinite(n) & (n > min_step_cm)
    d[:-1][ok] = step[ok] / n[ok, None]
    return d


def orientation_verdict(positions: np.ndarray, orientations: np.ndarray) -> str:
    """"agrees" (the orientations point along the motion), "flipped_y" (they do with sin negated),
    "disagrees" (neither) or "none" (no orientations, or no motion to compare with)."""
    o = np.asarray(orientations, dtype=np.float64)
    m = motion_directions(positions)
    ok = np.all(np.isfinite(o), axis=1) & np.all(np.isfinite(m), axis=1) & (np.hypot(o[:, 0], o[:, 1]) > 1e-9)
    if ok.sum() < 10:
        return "none"
    on = o[ok] / np.hypot(o[ok, 0], o[ok, 1])[:, None]
    as_is = float(np.mean(np.sum(on * m[ok], axis=1)))
    flipped = float(np.mean(on[:, 0] * m[ok, 0] - on[:, 1] * m[ok, 1]))
    if as_is >= AGREE:
        return "agrees"
    if flipped >= AGREE:
        return "flipped_y"
    return "disagrees"


def headings_to_draw(positions: np.ndarray, orientations: np.ndarray) -> tuple[np.ndarray, str]:
    """(T,) headings (rad, counter-clockwise from +x; NaN where unknown) that agree with the motion, and
    the verdict: the stored ones when they agree, mirrored back when flipped in y, else the motion's."""
    verdict = orientation_verdict(positions, orientations)
    o = np.asarray(orientations, dtype=np.float64)
    if verdict == "agrees":
        return np.arctan2(o[:, 1], o[:, 0]), verdict
    if verdict == "flipped_y":
        return np.arctan2(-o[:, 1], o[:, 0]), verdict
    m = motion_directions(positions)
    h = np.arctan2(m[:, 1], m[:, 0])
    # hold the last known direction over short and lost steps
    last = np.nan
    for i in range(len(h)):
        if np.isfinite(h[i]):
            last = h[i]
        else:
            h[i] = last
    return h, verdict
