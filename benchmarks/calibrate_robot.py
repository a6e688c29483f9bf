"""Calibrate the simulated robot's speed ramps and turning against the real RoboFish trial.

The simulated differential drive (controller/robot/simulated.py, docs/robot.md) ramps its forward speed up
by at most ``accel_cm_s2`` and down by at most ``decel_cm_s2``. The lead phase drives in bursts of 15 cm
(docs/method.md §6), so how fast the robot gets within a burst is set by these ramps, not by the speed
caps: the real robot of ``robot-trials/`` (one trial, 20 Hz) never exceeded 16.4 cm/s (99.9th
percentile of its speed over 0.25 s), although its lead cap is 21.8 cm/s and the RoboFish hardware allows
35 cm/s.

This script compares the upper part of the robot's speed distribution (the 75th to 99th percentiles,
where the bursts are; the lower part is the robot waiting for its fish, which depends on the fish) between
the real trial and simulated trials (fixed and competent, the compiled engine, one fish each) for a grid
of ramps, and prints the distance of each:

    python benchmarks/calibrate_robot.py [--data DIR] [--trials 6] [--set SECTION.KEY=JSON ...]

With ``--turning`` it does the same for the heading controller (``heading_kp`` and
``max_turn_rate_rad_s``, a grid): the upper quarter (75th to 99th percentiles) of the robot's turn rate
|heading change| over 0.2 s, in deg/s. Below the 75th percentile the real rates are mostly the tracker's
noise on the heading. The real robot's stored orientation has the image's y axis (its angle is the
negative of its direction of motion's; docs/robot.md), which does not change a turn rate's size.

Speeds in cm/s from positions smoothed over 0.25 s, in both the real and the simulated tracks.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from scipy.ndimage import uniform_filter1d

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from controller.config import load_config  # noqa: E402

DATA = ROOT / ".." / "shared" / "data" / "robot-trials"
QUANTILES = np.linspace(0.75, 0.99, 25)
TURN_WINDOW_S = 0.2
TURN_GRID = ((6.0, 6.0), (3.0, 3.0), (2.0, 3.0), (1.5, 6.0), (1.5, 3.0), (1.25, 6.0), (1.25, 3.0), (1.0, 6.0), (1.0, 3.0),
             (0.75, 6.0))
GRID = ((40.0, 80.0), (30.0, 40.0), (25.0, 30.0), (20.0, 30.0), (20.0, 25.0), (15.0, 25.0), (15.0, 20.0),
        (12.0, 20.0), (10.0, 15.0))


def smoothed_speed_cm_s(positions_cm: np.ndarray, rate_hz: float, window_s: float = 0.25) -> np.ndarray:
    """Speed (cm/s) of positions smoothed over ``window_s`` (a running mean of the positions, then of the
    frame-to-frame speeds); frames with a missing position are dropped."""
    from controller.analysis.summary import speed_cm_s

    n = max(1, int(round(window_s * rate_hz)))
    p = np.asarray(positions_cm, dtype=float)
    p = p[np.isfinite(p).all(axis=1)]
    v = speed_cm_s(uniform_filter1d(p, n, axis=0), 1.0 / rate_hz)[1:]
    return uniform_filter1d(v, n)


def turn_rate_deg_s(heading_rad: np.ndarray, rate_hz: float, window_s: float = TURN_WINDOW_S) -> np.ndarray:
    """|heading change| over ``window_s`` divided by it (deg/s), the change wrapped to [-180, 180] deg;
    windows with a missing heading are dropped."""
    k = max(1, int(round(window_s * rate_hz)))
    h = np.asarray(heading_rad, dtype=float)
    dh = np.abs(np.angle(np.exp(1j * (h[k:] - h[:-k]))))
    dh = dh[np.isfinite(dh)]
    return np.degrees(dh) * rate_hz / k


def real_turn_rates(folder: Path) -> np.ndarray:
    """The real robot's turn rate (deg/s) over every trial in ``folder``."""
    from benchmarks.robot_trial_fish import real_trial_tracks

    return np.concatenate([turn_rate_deg_s(tr.robot.headings_rad, 1.0 / tr.dt_s)
                           for _, tr in real_trial_tracks(folder, need_fish=False)])


def real_speeds(folder: Path) -> np.ndarray:
    """The real robot's smoothed speed (cm/s) over every trial in ``folder``."""
    from benchmarks.robot_trial_fish import real_tracks

    trials = real_tracks(folder, need_fish=False)
    return np.concatenate([smoothed_speed_cm_s(robot, 1.0 / dt) for _, _, robot, dt in trials])


def _trial(args: tuple[dict, str, int]) -> np.ndarray:
    from controller.config import config_from_dict
    from controller.trial_log import Stage
    from controller.sim import compiled_trial

    cfg_dict, mode, seed, what = args
    cfg = config_from_dict(cfg_dict)
    _, rec = compiled_trial.run_seeded(cfg, mode, seed)
    trial = rec["stage"] == Stage.TRIAL
    if what == "turn":
        return turn_rate_deg_s(rec["robot"][trial, 2], 1.0 / cfg.dt_s)
    return smoothed_speed_cm_s(rec["robot"][trial, :2], 1.0 / cfg.dt_s)


def quantile_distance(values: np.ndarray, quantiles, reference_values) -> float:
    """Mean absolute difference between the ``quantiles`` of ``values`` and a reference's values at them (in
    the values' unit)."""
    return float(np.mean(np.abs(np.quantile(values, quantiles) - np.asarray(reference_values, dtype=float))))


def upper_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Mean absolute difference of the 75th..99th percentiles (in the values' unit): the Wasserstein
    distance of the distributions' upper quarter."""
    return quantile_distance(a, QUANTILES, np.quantile(b, QUANTILES))


def main(argv: list[str] | None = None) -> int:
    from controller.config import config_to_dict

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="folder of real robot trials (robofish format)")
    ap.add_argument("--trials", type=int, default=6, help="simulated trials per mode and ramp pair")
    ap.add_argument("--seed", type=int, default=700_000)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=JSON")
    ap.add_argument("--turning", action="store_true",
                    help="calibrate the heading controller (heading_kp, max_turn_rate_rad_s) on the turn rates")
    args = ap.parse_args(argv)
    over: dict = {}
    for item in args.set:
        key, _, val = item.partition("=")
        sect, _, name = key.partition(".")
        over.setdefault(sect, {})[name] = json.loads(val)
    base = config_to_dict(load_config(None, over or None))
    if args.turning:
        return calibrate(args, base, ("heading_kp", "max_turn_rate_rad_s"), TURN_GRID, "turn",
                         real_turn_rates(args.data), "deg/s", 0)
    return calibrate(args, base, ("accel_cm_s2", "decel_cm_s2"), GRID, "speed", real_speeds(args.data),
                     "cm/s", 1)


def calibrate(args, base: dict, keys: tuple[str, str], grid, what: str, real: np.ndarray, unit: str,
              digits: int) -> int:
    """For each pair of values of the two [robot] ``keys`` in ``grid``: the simulated robot's ``what``
    ("speed" or "turn") over --trials fixed and --trials competent trials, its percentiles and the distance
    of its upper quarter from the real robot's; prints a markdown table and the closest pair."""
    from concurrent.futures import ProcessPoolExecutor

    pct = (50, 75, 90, 95, 99)
    label = "speed" if what == "speed" else "turn rate"
    print(f"real robot: {label} percentiles {pct}: {np.percentile(real, pct).round(digits).tolist()} {unit}")
    print(f"| {', '.join(keys)} | fixed p50/p75/p90/p95/p99 | competent p50/p75/p90/p95/p99 | "
          f"distance of the upper quarter ({unit}), fixed / competent |")
    print("| --- | --- | --- | --- |")
    t0 = time.perf_counter()
    best = None
    with ProcessPoolExecutor() as pool:
        for a, b in grid:
            d = {**base, "robot": {**base["robot"], keys[0]: a, keys[1]: b}}
            cells, dist = [], []
            for mode in ("fixed", "competent"):
                v = np.concatenate(list(pool.map(_trial, [(d, mode, args.seed + i, what)
                                                          for i in range(args.trials)])))
                cells.append("/".join(f"{x:.{digits}f}" for x in np.percentile(v, pct)))
                dist.append(upper_distance(v, real))
            mean = float(np.mean(dist))
            if best is None or mean < best[0]:
                best = (mean, a, b)
            print(f"| {a:g}, {b:g} | {cells[0]} | {cells[1]} | {dist[0]:.{digits + 1}f} / {dist[1]:.{digits + 1}f} "
                  f"(mean {mean:.{digits + 1}f}) |", flush=True)
    print(f"closest: {keys[0]} {best[1]:g}, {keys[1]} {best[2]:g} (mean distance {best[0]:.{digits + 1}f} {unit}); "
          f"{time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
