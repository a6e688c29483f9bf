"""The per-trial arrays behind an experiment's figures (docs/method.md §8, §9), read from one track file.

:func:`trial_series` reads what the summary (controller/analysis/summary.py) reduces to single numbers
and keeps the compact arrays the figures need, all in trial time (s since the trial proper began, i.e.
since the fish left the start box; the whole file for a foreign track):

    avoidance_bin_s, avoidance      mean avoidance score per AVOIDANCE_BIN_S of trial time (None where no value)
    follow_episodes_s               [[start, end], ...] follow episodes (docs/method.md §8)
    approach_starts_s               start of each approach phase
    approach_robot_speed_cm_s       mean robot speed in each approach phase (cm/s)
    approach_fish_speed_cm_s        mean fish speed in each approach phase (cm/s)
    carefulness_counts              the trial's carefulness values (every step of the trial proper) counted
                                    into the 10 bins [0, .1], (.1, .2], ... (.9, 1] (docs/method.md §4)
    carefulness_sum, carefulness_n  their sum and number (for the pooled mean)
    duration_s                      length of the trial proper

Everything is JSON-safe (floats, ints, None), so a service can cache it per track file.
"""

from __future__ import annotations

import math

import numpy as np

from controller.analysis.episodes import runs
from controller.analysis.summary import speed_cm_s, summarise
from controller.config import TanksideConfig
from controller.trial_log import Phase, Stage
from controller.tracks import Track

AVOIDANCE_BIN_S = 5.0
CAREFULNESS_BINS = 10


def carefulness_bin(values) -> np.ndarray:
    """Bin index 0..9 of each carefulness value: [0, .1] -> 0, (.1, .2] -> 1, ... (.9, 1] -> 9
    (docs/method.md §4). Values are rounded to 9 decimals first so that 0.3 lands in (.2, .3]."""
    a = np.round(np.asarray(values, dtype=np.float64) * CAREFULNESS_BINS, 9)
    return np.clip(np.ceil(a) - 1, 0, CAREFULNESS_BINS - 1).astype(int)


def carefulness_counts(values) -> list[int]:
    """Counts of the finite carefulness values in the 10 bins of :func:`carefulness_bin`."""
    a = np.asarray(values, dtype=np.float64)
    a = a[np.isfinite(a)]
    return np.bincount(carefulness_bin(a), minlength=CAREFULNESS_BINS).astype(int).tolist() if a.size else [0] * 10


def binned_means(x: np.ndarray, steps_per_bin: int) -> list[float | None]:
    """Mean of the finite values of ``x`` in consecutive bins of ``steps_per_bin`` (the last one may be shorter)."""
    out: list[float | None] = []
    for i in range(0, len(x), steps_per_bin):
        chunk = x[i:i + steps_per_bin]
        chunk = chunk[np.isfinite(chunk)]
        out.append(round(float(chunk.mean()), 6) if chunk.size else None)
    return out


def _mean_or_none(x: np.ndarray) -> float | None:
    x = x[np.isfinite(x)]
    return round(float(x.mean()), 6) if x.size else None


def trial_series(track: Track, cfg: TanksideConfig, summary: dict | None = None) -> dict:
    """The figure arrays of one trial (see the module docstring). ``summary``: the file's summary, if
    already computed (from :func:`controller.analysis.summary.summarise`)."""
    summary = summary if summary is not None else summarise(track, cfg)
    dt = track.dt_s
    ts = track.tankside
    ours = ts is not None and "phase" in ts and "stage" in ts and track.params.get("phases_known", True)
    n = track.n_steps
    s0, s1 = 0, n
    phase = None
    if ours:
        trial = np.flatnonzero(np.asarray(ts["stage"]) == Stage.TRIAL)
        s0, s1 = (int(trial[0]), int(trial[-1]) + 1) if trial.size else (n, n)
        phase = np.asarray(ts["phase"])
    t0 = s0 * dt

    def rel(t: float) -> float:
        return round(t - t0, 6)

    avoid = None
    careful = None
    if ours and "avoidance_score" in ts:
        avoid = np.asarray(ts["avoidance_score"], dtype=np.float64)[s0:s1]
        careful = np.asarray(ts["carefulness"], dtype=np.float64)[s0:s1] if "carefulness" in ts else None
    elif track.robot is not None:
        from controller.metrics import score_arrays

        avoid = score_arrays(track.fish[0].positions, track.robot.positions, cfg.metrics, dt)["avoidance"]
    steps_per_bin = max(1, int(round(AVOIDANCE_BIN_S / dt)))

    starts: list[float] = []
    robot_v: list[float | None] = []
    fish_v: list[float | None] = []
    if phase is not None:
        fish_speed = speed_cm_s(track.fish[0].positions, dt)
        robot_speed = speed_cm_s(track.robot.positions, dt) if track.robot is not None else None
        for a, b in runs(phase[s0:s1] == Phase.APPROACH):
            starts.append(round(a * dt, 6))
            fish_v.append(_mean_or_none(fish_speed[s0 + a:s0 + b]))
            robot_v.append(_mean_or_none(robot_speed[s0 + a:s0 + b]) if robot_speed is not None else None)
    finite_careful = careful[np.isfinite(careful)] if careful is not None else np.zeros(0)
    return {
        "duration_s": round((s1 - s0) * dt, 6),
        "avoidance_bin_s": steps_per_bin * dt,
        "avoidance": binned_means(avoid, steps_per_bin) if avoid is not None else [],
        "follow_episodes_s": [[rel(a), rel(b)] for a, b in summary.get("follow_episodes") or []],
        "approach_starts_s": starts,
        "approach_robot_speed_cm_s": robot_v,
        "approach_fish_speed_cm_s": fish_v,
        "carefulness_counts": carefulness_counts(finite_careful),
        "carefulness_sum": float(finite_careful.sum()),
        "carefulness_n": int(finite_careful.size),
    }


def approaches_before_follow(episodes_s, approach_starts_s, follow_s: float) -> int | None:
    """The number of approaches begun before the accumulated following reached ``follow_s`` seconds
    (docs/method.md §8); None if the trial's following never reached it."""
    acc = 0.0
    reached = None
    for a, b in episodes_s:
        if acc + (b - a) >= follow_s - 1e-9:
            reached = a + max(0.0, follow_s - acc)
            break
        acc += b - a
    if reached is None:
        return None
    return sum(1 for s in approach_starts_s if s < reached)


def follow_duration_grid(max_s: float, step_s: float = 10.0) -> list[float]:
    """The x axis of the approaches-for-following figure: step_s, 2 step_s, ... up to max_s."""
    k = max(1, int(math.floor(max_s / step_s + 1e-9)))
    return [round(step_s * (i + 1), 6) for i in range(k)]
