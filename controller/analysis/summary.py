"""The per-trial metrics of docs/method.md §8 for any track file (ours or foreign).

``summarise(track, cfg)`` is what `tankside analyze` prints and what `tankside simulate` stores with a
trial: both call it on the written file, so they always agree.

Times are in seconds since the file's first sample. The span analysed ("the trial proper") is, for our
files, the steps of stage TRIAL (from the moment the fish left the start box to the end of the trial);
for a foreign file without /tankside, the whole file, with every frame taken as lead (docs/method.md §8) and the
scores computed from the positions with :func:`controller.metrics.score_arrays`.
"""

from __future__ import annotations

from typing import TypedDict

import numpy as np

from controller.analysis.episodes import follow_episodes, runs
from controller.config import TanksideConfig
from controller.trial_log import Phase, Stage
from controller.tracks import Track



class TrialSummary(TypedDict):
    """One trial's summary, as :func:`summarise` gives it, the worker's Finish carries it, the database
    stores it and ``GET /api/trials/{id}`` serves it (JSON; docs/analysis.md says what each key means).
    Times in s since the file's first sample, speeds in cm/s; None where a measure does not apply (no
    approach phases in a file without phases, no trial stage ...)."""

    mode: str | None  # the mode recorded with the trial; None for a file without phases
    status: str | None  # the trial's end (EndReason's value), from its ending event
    fish: str
    frequency_hz: float
    file_duration_s: float
    duration_s: float  # the trial proper
    left_start_box_s: float | None
    follow_episodes: list[list[float]]  # [start_s, end_s] of each episode
    follow_count: int
    follow_total_s: float
    follow_mean_s: float  # total / count, 0 when none
    approach_count: int | None
    approaches_before_follow: int | None  # before follow_before_approaches_s of following in total
    follow_before_approaches_s: float
    approach_duration_mean_s: float | None
    follow_by_approach_s: list[float] | None  # following after each approach, up to the next one
    avoidance_mean: float | None
    carefulness_mean: float | None
    robot_speed_approach_mean: float | None  # cm/s
    fish_speed_approach_mean: float | None  # cm/s
    fish_speed_mean: float | None  # cm/s, the trial proper
    notes: list[str]


_TIME_DECIMALS = 6  # times are multiples of dt; rounding removes float noise such as 8.040000000000001


def _t(i: float, dt_s: float) -> float:
    return round(float(i) * dt_s, _TIME_DECIMALS)


def _mean(x: np.ndarray | None) -> float | None:
    """Mean of the finite values; None when there are none (JSON-safe)."""
    if x is None:
        return None
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else None


def speed_cm_s(positions: np.ndarray, dt_s: float) -> np.ndarray:
    """|p_t - p_{t-1}| / dt per step (cm/s); NaN at t = 0 and next to lost samples."""
    p = np.asarray(positions, dtype=np.float64)
    v = np.full(len(p), np.nan)
    if len(p) > 1:
        v[1:] = np.hypot(p[1:, 0] - p[:-1, 0], p[1:, 1] - p[:-1, 1]) / dt_s
    return v


def step_of_follow_total(episodes: list[tuple[int, int]], total_steps: float) -> float | None:
    """The step at which the accumulated following reaches ``total_steps`` (None if it never does)."""
    acc = 0.0
    for a, b in episodes:
        if acc + (b - a) >= total_steps:
            return a + (total_steps - acc)
        acc += b - a
    return None


def _status(track: Track) -> str | None:
    """Why the trial ended: the typed ``end_reason`` of its last ending event (None if it has none)."""
    for ev in reversed(track.events):
        if ev.end_reason is not None:
            return ev.end_reason
    return None


def summarise(track: Track, cfg: TanksideConfig) -> TrialSummary:
    """docs/method.md §8 per-trial metrics (see docs/analysis.md for every key)."""
    from controller.metrics import score_arrays  # local: the metrics module is only needed for foreign files

    an = cfg.analysis
    dt = track.dt_s
    n = track.n_steps
    notes: list[str] = list(track.notes)
    fish = track.fish[0]
    robot = track.robot
    if len(track.fish) > 1:
        notes.append(f"{len(track.fish)} fish in the file: metrics for {fish.name!r}")
    ts = track.tankside
    # A file tracked from a video (`tankside track`) has a /tankside group but no behaviour phases.
    ours = ts is not None and "phase" in ts and "stage" in ts and track.params.get("phases_known", True)
    phase = None
    careful = None
    left_box_s = None
    if ours:
        stage = np.asarray(ts["stage"])
        phase = np.asarray(ts["phase"])
        trial = np.flatnonzero(stage == Stage.TRIAL)
        if trial.size:
            s0, s1 = int(trial[0]), int(trial[-1]) + 1
            if track.params.get("use_start_box", True) and track.params.get("mode", "none") != "none":
                left_box_s = _t(s0, dt)
        else:
            s0 = s1 = n
            notes.append("the trial never started (the fish did not leave the start box)")
        lead = phase[s0:s1] == Phase.LEAD
        follow = np.asarray(ts["follow_score"], dtype=np.float64)[s0:s1]
        avoid = np.asarray(ts["avoidance_score"], dtype=np.float64)[s0:s1]
        careful = np.asarray(ts["carefulness"], dtype=np.float64)[s0:s1]
        if robot is None:
            notes.append("no robot in this trial: no scores, no follow episodes")
    else:
        s0, s1 = 0, n
        notes.append("no phase information: every frame taken as lead")
        lead = np.ones(n, dtype=bool)
        if robot is not None:
            scores = score_arrays(fish.positions, robot.positions, cfg.metrics, dt)
            follow, avoid = scores["follow"], scores["avoidance"]
            notes.append("scores computed from the positions (docs/method.md §3)")
        else:
            follow = avoid = None
            notes.append("no robot entity: no scores, no follow episodes")

    rate = 1.0 / dt
    if abs(rate - cfg.protocol.control_rate_hz) > 1e-6 and (an.bridge_gap_steps or an.min_episode_steps):
        notes.append(
            f"episode rules in steps at {rate:g} Hz: gaps < {an.bridge_gap_steps} steps "
            f"({an.bridge_gap_steps * dt:g} s) bridged, episodes < {an.min_episode_steps} steps "
            f"({an.min_episode_steps * dt:g} s) dropped"
        )

    # follow episodes over the trial proper (its borders are the episodes' borders), as file steps
    if follow is not None:
        episodes = [(a + s0, b + s0) for a, b in follow_episodes(
            lead, follow, an.follow_threshold, an.bridge_gap_steps, an.min_episode_steps)]
    else:
        episodes = []
    total_steps = sum(b - a for a, b in episodes)
    count = len(episodes)

    # approach phases (ours only)
    if phase is not None:
        approaches = [(a + s0, b + s0) for a, b in runs(phase[s0:s1] == Phase.APPROACH)]
        approach_mask = np.zeros(n, dtype=bool)
        approach_mask[s0:s1] = phase[s0:s1] == Phase.APPROACH
        x_steps = an.follow_before_approaches_s / dt
        reached = step_of_follow_total(episodes, x_steps)
        before = None if reached is None else sum(1 for a, _ in approaches if a < reached)
        fish_speed = speed_cm_s(fish.positions, dt)
        robot_speed = speed_cm_s(robot.positions, dt) if robot is not None else None
        fish_speed_approach = _mean(fish_speed[approach_mask]) if approaches else None
        robot_speed_approach = _mean(robot_speed[approach_mask]) if approaches and robot is not None else None
        # following after each approach: the episode steps from its start to the next approach's start
        ep_mask = np.zeros(n, dtype=bool)
        for a, b in episodes:
            ep_mask[a:b] = True
        starts = [a for a, _ in approaches] + [s1]
        by_approach = [_t(int(ep_mask[starts[i]:starts[i + 1]].sum()), dt) for i in range(len(approaches))]
        approach_count: int | None = len(approaches)
        approach_duration = (_t(sum(b - a for a, b in approaches), dt) / len(approaches)) if approaches else None
    else:
        approaches = []
        approach_count = before = fish_speed_approach = robot_speed_approach = approach_duration = None
        by_approach = None
        notes.append("no approach phases in a file without phases: approach metrics are null")

    summary: TrialSummary = {
        "mode": track.params.get("mode") if ours else None,
        "status": _status(track),
        "fish": fish.name,
        "frequency_hz": float(track.frequency_hz),
        "file_duration_s": _t(n, dt),
        "duration_s": _t(s1 - s0, dt),
        "left_start_box_s": left_box_s,
        "follow_episodes": [[_t(a, dt), _t(b, dt)] for a, b in episodes],
        "follow_count": count,
        "follow_total_s": _t(total_steps, dt),
        "follow_mean_s": round(total_steps * dt / count, _TIME_DECIMALS) if count else 0.0,
        "approach_count": approach_count,
        "approaches_before_follow": before,
        "follow_before_approaches_s": float(an.follow_before_approaches_s),
        "approach_duration_mean_s": None if approach_duration is None else round(approach_duration, _TIME_DECIMALS),
        "follow_by_approach_s": by_approach,
        "avoidance_mean": _mean(avoid),
        "carefulness_mean": _mean(careful) if careful is not None else None,
        "robot_speed_approach_mean": robot_speed_approach,
        "fish_speed_approach_mean": fish_speed_approach,
        "fish_speed_mean": _mean(speed_cm_s(fish.positions, dt)[s0:s1]),
        "notes": notes,
    }
    return summary

