"""The fish of the lab's real robot trial beside the simulated fish: how close it follows, how often it is
lost, and what it does while it does not follow; and how the robot moves meanwhile.

For each track (the real trial of ``robot-trials/``, 20 Hz, mode and phases not recorded; and simulated
competent and fixed trials, the compiled engine, the trial proper only) the script computes, from positions
(and the robot's headings), with the follow and avoidance scores of docs/method.md §3 recomputed from them:

- following: the share of frames with the follow score O > 0.4; while following, the fish-robot distance
  (median, 75th percentile), the share of those frames beyond 28 cm and the fish's median speed;
- not following (O <= 0.4): the fish's median speed, its median distance from the robot and the share of
  frames beyond the 56 cm interaction zone;
- lead losses: stretches of more than 1 s with the fish farther than 28 cm (the lead phase's rule for going
  back to approach, docs/method.md §6), per 10 minutes, and how many of them begin while O > 0.4;
- the mean avoidance score;
- the robot: its speed while the fish follows (median, 75th percentile, over 0.2 s) and, where its headings
  are given, the share of frames in which it turns on the spot (faster than 30 deg/s over 0.2 s while slower
  than 2 cm/s over 0.25 s, as benchmarks/calibrate_robot.py measures both).

    python benchmarks/robot_trial_fish.py [--data DIR] [--trials 10] [--seed 500000]

docs/guppy-model.md ("What still differs") quotes its figures. Distances in cm, speeds in cm/s.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.analysis.episodes import runs  # noqa: E402
from controller.config import load_config  # noqa: E402
from controller.metrics import score_arrays  # noqa: E402

if TYPE_CHECKING:
    from controller.tracks import Track

DATA = ROOT / ".." / "shared" / "data" / "robot-trials"


def lead_losses(distance_cm: np.ndarray, dt_s: float, far_cm: float = 28.0,
                after_s: float = 1.0) -> list[tuple[int, int]]:
    """The stretches (start, end) of more than ``after_s`` with the fish farther than ``far_cm`` (the lead
    phase's rule, docs/method.md §6: [lead] wait_within_cm, lose_after_s)."""
    return [(s, e) for s, e in runs(distance_cm > far_cm) if (e - s) * dt_s > after_s]


SPIN_DEG_S = 30.0  # turning on the spot: faster than this ...
SPIN_SLOWER_CM_S = 2.0  # ... while slower than this


def window_speed(xy: np.ndarray, dt_s: float, window_s: float = 0.2) -> np.ndarray:
    """Speed (cm/s) over the ``window_s`` before each frame (NaN for the first frames)."""
    k = max(1, int(round(window_s / dt_s)))
    return np.r_[np.full(k, np.nan), np.hypot(*(xy[k:] - xy[:-k]).T) / (k * dt_s)]


def spinning_share(robot_xy: np.ndarray, robot_heading_rad: np.ndarray, dt_s: float) -> float:
    """Share of frames with the robot turning on the spot: turn rate over 0.2 s above SPIN_DEG_S while its
    speed (positions smoothed over 0.25 s, benchmarks/calibrate_robot.py) is below SPIN_SLOWER_CM_S."""
    from benchmarks.calibrate_robot import smoothed_speed_cm_s, turn_rate_deg_s

    rate = 1.0 / dt_s
    turn = turn_rate_deg_s(robot_heading_rad, rate)
    speed = smoothed_speed_cm_s(robot_xy, rate)
    n = min(len(turn), len(speed))
    return float(np.mean((turn[:n] > SPIN_DEG_S) & (speed[:n] < SPIN_SLOWER_CM_S))) if n else float("nan")


def describe(fish_xy: np.ndarray, robot_xy: np.ndarray, dt_s: float, cfg,
             robot_heading_rad: np.ndarray | None = None) -> dict:
    """The figures of the module docstring for one track (frames where both are tracked), with the
    thresholds of ``cfg``: [analysis] follow_threshold, [lead] wait_within_cm and lose_after_s, [metrics]
    interaction_zone_cm. ``robot_spinning`` is NaN without the robot's headings."""
    far_cm, zone_cm = cfg.lead.wait_within_cm, cfg.metrics.interaction_zone_cm
    ok = np.isfinite(fish_xy).all(1) & np.isfinite(robot_xy).all(1)
    spinning = (spinning_share(robot_xy[ok], np.asarray(robot_heading_rad)[ok], dt_s)
                if robot_heading_rad is not None else float("nan"))
    fish_xy, robot_xy = fish_xy[ok], robot_xy[ok]
    d = np.hypot(*(fish_xy - robot_xy).T)
    speed = np.r_[np.nan, np.hypot(*np.diff(fish_xy, axis=0).T) / dt_s]
    robot_speed = window_speed(robot_xy, dt_s)
    sc = score_arrays(fish_xy, robot_xy, cfg.metrics, dt_s)
    follow = sc["follow"] > cfg.analysis.follow_threshold
    lost = lead_losses(d, dt_s, far_cm, cfg.lead.lose_after_s)
    minutes = len(d) * dt_s / 60.0
    idle = ~follow
    return {
        "minutes": minutes,
        "following_share": float(follow.mean()),
        "following_distance_p50": float(np.median(d[follow])) if follow.any() else np.nan,
        "following_distance_p75": float(np.percentile(d[follow], 75)) if follow.any() else np.nan,
        "following_beyond_28": float((d[follow] > far_cm).mean()) if follow.any() else np.nan,
        "following_speed_p50": float(np.nanmedian(speed[follow])) if follow.any() else np.nan,
        "idle_speed_p50": float(np.nanmedian(speed[idle])) if idle.any() else np.nan,
        "idle_distance_p50": float(np.median(d[idle])) if idle.any() else np.nan,
        "idle_beyond_zone": float((d[idle] > zone_cm).mean()) if idle.any() else np.nan,
        "losses_per_10_min": len(lost) / minutes * 10.0,
        "losses_while_following": sum(1 for s, _ in lost if follow[s]) / max(len(lost), 1),
        "avoidance_mean": float(np.nanmean(sc["avoidance"])),
        "robot_following_speed_p50": float(np.nanmedian(robot_speed[follow])) if follow.any() else np.nan,
        "robot_following_speed_p75": float(np.nanpercentile(robot_speed[follow], 75)) if follow.any() else np.nan,
        "robot_spinning": spinning,
    }


def real_trial_tracks(folder: Path, need_fish: bool = True) -> list[tuple[str, Track]]:
    """(file name, controller.tracks.Track) of each robot trial in ``folder`` (files without a robot, and
    with ``need_fish`` without a fish, are left out); exits with a message if the folder has none."""
    from controller.tracks import read_track

    files = sorted(folder.glob("*.hdf5"))
    if not files:
        raise SystemExit(f"no robot trial (*.hdf5) in {folder}; pass --data DIR")
    out = []
    for f in files:
        tr = read_track(f)
        if tr.robot is None or (need_fish and not tr.fish):
            continue
        out.append((f.name, tr))
    return out


def real_tracks(folder: Path, need_fish: bool = True) -> list[tuple[str, np.ndarray | None, np.ndarray, float]]:
    """(file name, fish positions or None, robot positions, dt_s) of each robot trial in ``folder``
    (real_trial_tracks)."""
    return [(name, tr.fish[0].positions if tr.fish else None, tr.robot.positions, tr.dt_s)
            for name, tr in real_trial_tracks(folder, need_fish)]


def simulated_tracks(cfg, n: int, seed: int) -> list[tuple[str, np.ndarray, np.ndarray, float, np.ndarray, int]]:
    """``n`` trials alternating competent / fixed (controller.insilico.plan_trials), the trial proper: (mode,
    fish positions, robot positions, dt_s, robot headings, approach phases)."""
    from controller.analysis.summary import summarise
    from controller.insilico import plan_trials
    from controller.trial_log import STAGE_NAMES
    from controller.sim import compiled_trial

    trial_stage = STAGE_NAMES.index("trial")
    out = []
    for spec in plan_trials("fixed", n, seed, None):
        run, rec = compiled_trial.run_seeded(cfg, spec.mode, spec.seed)
        keep = rec["stage"] == trial_stage
        approaches = summarise(compiled_trial.compiled_track(run, rec), cfg)["approach_count"]
        out.append((spec.mode, rec["fish"][keep, :2], rec["robot"][keep, :2], run.dt_s, rec["robot"][keep, 2],
                    approaches))
    return out


ROWS = (
    ("following (O > 0.4), share of frames", "following_share", "{:.2f}"),
    ("  distance while following, median / p75 (cm)", ("following_distance_p50", "following_distance_p75"), "{:.1f}"),
    ("  share of following frames beyond 28 cm", "following_beyond_28", "{:.2f}"),
    ("  fish speed while following, median (cm/s)", "following_speed_p50", "{:.1f}"),
    ("not following: fish speed, median (cm/s)", "idle_speed_p50", "{:.1f}"),
    ("  distance, median (cm)", "idle_distance_p50", "{:.1f}"),
    ("  share beyond the 56 cm zone", "idle_beyond_zone", "{:.2f}"),
    ("lead losses (> 28 cm for > 1 s) per 10 min", "losses_per_10_min", "{:.1f}"),
    ("  share of them starting while O > 0.4", "losses_while_following", "{:.2f}"),
    ("mean avoidance score", "avoidance_mean", "{:.2f}"),
    ("robot speed while the fish follows, median / p75 (cm/s)", ("robot_following_speed_p50",
                                                                 "robot_following_speed_p75"), "{:.1f}"),
    ("robot turning on the spot (> 30 deg/s while < 2 cm/s), share of frames", "robot_spinning", "{:.3f}"),
)


def _cell(stats: list[dict], key, fmt: str) -> str:
    keys = key if isinstance(key, tuple) else (key,)
    return " / ".join(fmt.format(float(np.nanmedian([s[k] for s in stats]))) for k in keys)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="folder of real robot trials (robofish format)")
    ap.add_argument("--trials", type=int, default=10, help="simulated trials (competent and fixed alternating)")
    ap.add_argument("--seed", type=int, default=500_000)
    args = ap.parse_args(argv)
    if args.trials < 0:
        ap.error("--trials must be 0 or more")
    cfg = load_config(None)
    real = [describe(tr.fish[0].positions, tr.robot.positions, tr.dt_s, cfg, tr.robot.headings_rad)
            for _, tr in real_trial_tracks(args.data)]
    sim = simulated_tracks(cfg, args.trials, args.seed)
    groups = {"real robot trial": real}
    for mode in ("competent", "fixed"):
        rows = [describe(f, r, dt, cfg, h) for m, f, r, dt, h, _ in sim if m == mode]
        if rows:
            groups[f"simulated {mode} (median of {len(rows)})"] = rows
    print(f"real: {sum(s['minutes'] for s in real):.1f} min in {len(real)} file(s) from {args.data}")
    for mode in ("competent", "fixed"):
        counts = [a for m, *_, a in sim if m == mode]
        if counts:
            print(f"simulated {mode}: approach phases per trial, median {np.median(counts):.0f}")
    print("| figure | " + " | ".join(groups) + " |")
    print("| --- |" + " --- |" * len(groups))
    for label, key, fmt in ROWS:
        print(f"| {label} | " + " | ".join(_cell(stats, key, fmt) for stats in groups.values()) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
