"""Derive the compact reference of the real tracks that the tests and the calibration use without the files.

The real tracks are the RoboFish lab's published recordings in the robofish track format 1.0: a folder
``live-pairs/`` (pairs of female guppies, no robot, 25 Hz) and a folder ``robot-trials/`` (one RoboFish
trial with one live fish, 20 Hz). Given that folder, this script writes

- ``tests/support/data/reference_live_pairs.json``: each file's layout (entities, rate, frames) and, pooled over
  all files, the distributions that a fish model is judged on (docs/method.md §11), exactly as
  ``tankside evaluate`` computes them (``controller.analysis.evaluate.set_values`` at 25 Hz): speed,
  heading change per step, distance to the nearest wall, distance between the two fish and follow speed.
  Each distribution is kept as its N quantiles at the midpoints (i + 0.5) / N, i = 0..N-1 (N = 500),
  which is all a Wasserstein distance needs (``quantile_error`` is the distance between the full values
  and their quantiles: the price of the compression). Also the floor: the Wasserstein distances between
  the files' two halves (alternate files, and the first vs second half in time).
- ``tests/support/data/reference_robot_trial.json``: the trial's layout, its per-trial summary
  (``controller.analysis.summary.summarise`` with the default configuration: the figures, not the file),
  the fish's speed quantiles, how often its naive orientations flip head and tail, and the upper
  quarter of the robot's turn rate (``benchmarks/calibrate_robot.py --turning``: the 75th..99th
  percentiles of |heading change| over 0.2 s, deg/s).

Numbers are rounded to 5 significant digits. Run it again whenever the analysis changes what it
measures; ``tests/benchmarks/test_reference_data.py`` recomputes both references from the files (when they are
there) and fails if the stored ones are stale.

Usage:  python benchmarks/make_reference.py --data DIR [--out tests/support/data]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.stats import wasserstein_distance

from benchmarks.calibrate_robot import QUANTILES as TURN_QUANTILES
from benchmarks.calibrate_robot import TURN_WINDOW_S, turn_rate_deg_s
from controller.analysis.evaluate import QUANTITIES, set_values
from controller.analysis.summary import summarise
from controller.config import TanksideConfig
from controller.tracks import Track, read_track

N_QUANTILES = 500
RATE_HZ = 25.0
LIVE_QUANTITIES = ("speed", "heading_change", "wall_distance", "iid", "follow")
FLOOR_QUANTITIES = ("speed", "wall_distance", "heading_change")
FLIP_DEG = 120.0  # a jump of the heading by more than this between frames counts as a head-tail flip
OUT = Path(__file__).resolve().parents[1] / "tests" / "support" / "data"


def sig(x: float, digits: int = 5) -> float | None:
    """x rounded to ``digits`` significant digits (None for NaN)."""
    x = float(x)
    if not math.isfinite(x):
        return None
    return float(f"{x:.{digits}g}")


def midpoint_quantiles(values: np.ndarray, n: int = N_QUANTILES) -> np.ndarray:
    """The n quantiles of ``values`` at (i + 0.5) / n: n equally weighted points standing for the values."""
    return np.quantile(np.asarray(values, dtype=np.float64), (np.arange(n) + 0.5) / n)


def layout(path: Path, track: Track) -> dict:
    return {
        "name": path.name,
        "frequency_hz": track.frequency_hz,
        "n_frames": track.n_steps,
        "entities": [[e.name, e.category] for e in track.entities.values()],
        "world_size_cm": [float(v) for v in track.attrs.get("world_size_cm", (100.0, 100.0))],
    }


def distribution(values: np.ndarray) -> dict:
    q = midpoint_quantiles(values)
    p10, med, p90 = np.percentile(values, [10, 50, 90])
    return {
        "n": int(values.size),
        "median": sig(med),
        "p10": sig(p10),
        "p90": sig(p90),
        "quantiles": [sig(v) for v in q],
        "quantile_error": sig(wasserstein_distance(values, q), 3),
    }


def _halves(tracks: list[Track]) -> dict:
    def floor(a: list[Track], b: list[Track]) -> dict:
        va, vb = set_values(a, RATE_HZ, (100.0, 100.0)), set_values(b, RATE_HZ, (100.0, 100.0))
        return {k: sig(wasserstein_distance(va[k], vb[k]), 3) for k in FLOOR_QUANTITIES}

    def cut(t: Track, first: bool) -> Track:
        m = t.n_steps // 2
        ents = {}
        for name, e in t.entities.items():
            sl = slice(0, m) if first else slice(m, None)
            ents[name] = type(e)(e.name, e.category, e.positions[sl], e.orientations[sl])
        return Track(**{**t.__dict__, "entities": ents})

    return {
        "alternate_files": floor(tracks[0::2], tracks[1::2]),
        "first_vs_second_half": floor([cut(t, True) for t in tracks], [cut(t, False) for t in tracks]),
    }


def live_pairs_reference(files: list[Path]) -> dict:
    tracks = [read_track(p) for p in files]
    values = set_values(tracks, RATE_HZ, (100.0, 100.0))
    units = {name: unit for name, unit, _ in QUANTITIES}
    return {
        "what": "real pairs of female guppies, no robot, 100 x 100 cm tank (the RoboFish lab's live-pair tracks)",
        "made_by": "benchmarks/make_reference.py",
        "rate_hz": RATE_HZ,
        "quantiles_at": f"(i + 0.5) / {N_QUANTILES}, i = 0..{N_QUANTILES - 1}",
        "files": [layout(p, t) for p, t in zip(files, tracks)],
        "quantities": {k: {"unit": units[k], **distribution(values[k])} for k in LIVE_QUANTITIES},
        "floor_wasserstein": _halves(tracks),
    }


def naive_flips(orientations: np.ndarray) -> int:
    h = np.arctan2(orientations[:, 1], orientations[:, 0])
    d = np.abs((np.diff(h) + np.pi) % (2 * np.pi) - np.pi)
    return int((d > math.radians(FLIP_DEG)).sum())


def robot_trial_reference(path: Path) -> dict:
    track = read_track(path)
    s = summarise(track, TanksideConfig())
    fish = track.fish[0]
    p = fish.positions.astype(np.float64)
    speed = np.hypot(*(p[1:] - p[:-1]).T) * track.frequency_hz
    speed = speed[np.isfinite(speed)]
    robot_turn = turn_rate_deg_s(track.robot.headings_rad, track.frequency_hz)
    keys = ("frequency_hz", "duration_s", "follow_count", "follow_total_s", "follow_mean_s", "avoidance_mean",
            "fish_speed_mean")
    return {
        "what": "one RoboFish trial, one live fish and the robot, no phase record (the RoboFish lab's robot trial)",
        "made_by": "benchmarks/make_reference.py",
        "file": layout(path, track),
        "robot_positions_finite": bool(np.isfinite(track.robot.positions).all()),
        "summary": {k: (sig(s[k]) if isinstance(s[k], float) else s[k]) for k in keys},
        "follow_episodes": [[sig(a), sig(b)] for a, b in s["follow_episodes"]],
        "notes": s["notes"],
        "fish_speed_quantiles_cm_s": [sig(v) for v in midpoint_quantiles(speed, 100)],
        "naive_head_tail_flips": naive_flips(fish.orientations),
        "flip_deg": FLIP_DEG,
        "robot_turn_rate_quantiles_deg_s": {
            "quantiles": [sig(q) for q in TURN_QUANTILES],
            "values": [sig(v) for v in np.quantile(robot_turn, TURN_QUANTILES)],
            "window_s": TURN_WINDOW_S,
        },
    }


def write(obj: dict, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, required=True, help="the folder holding live-pairs/ and robot-trials/")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args(argv)
    pairs = sorted((args.data / "live-pairs").glob("*.hdf5"))
    trials = sorted((args.data / "robot-trials").glob("*.hdf5"))
    if not pairs or not trials:
        print(f"no live-pairs/*.hdf5 and robot-trials/*.hdf5 under {args.data}", file=sys.stderr)
        return 2
    write(live_pairs_reference(pairs), args.out / "reference_live_pairs.json")
    write(robot_trial_reference(trials[0]), args.out / "reference_robot_trial.json")
    print(f"wrote {args.out / 'reference_live_pairs.json'} ({len(pairs)} files) and "
          f"{args.out / 'reference_robot_trial.json'} ({trials[0].name})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
