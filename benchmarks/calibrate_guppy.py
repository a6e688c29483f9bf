"""Calibration of the simulated guppy (docs/method.md §11) against real pairs of guppies.

Two simulated guppies without the robot (SimulatedWorld(n_fish=2, with_robot=False, fish_in_box=False)),
25 Hz, 360 s per simulated recording, as many recordings as there are real ones. Per fish and frame:

- speed (cm/s)            |p_t - p_{t-1}| * 25
- wall distance (cm)      distance to the nearest wall
- heading change (deg)    wrap(angle(o_t) - angle(o_{t-1})) from the orientation vectors. The data's
                          orientations are smooth (10-90 % of -6.9..6.5 deg per step, as docs/method.md §11 states);
                          the motion direction is dominated by tracking jitter whenever the fish is slow
                          (1-99 % of -128..129 deg), so the orientation is the one the data supports.

The pooled simulated distributions are compared with the pooled real ones by the Wasserstein distance
(scipy.stats.wasserstein_distance), next to the floor: the same distance between two halves of the real
data.

The real pairs are the RoboFish lab's live-pair tracks (robofish 1.0, 25 Hz): with ``--data DIR`` (a folder
of them) the comparison uses the files; without it, the compact reference kept in the repository
(tests/support/data/reference_live_pairs.json, made by benchmarks/make_reference.py: each distribution's 500
quantiles, which give the same distances to within its ``quantile_error``, and the floors measured on the
files). Usage:  python benchmarks/calibrate_guppy.py [--batches 3] [--data DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import h5py
import numpy as np
from scipy.stats import wasserstein_distance

from controller.config import TanksideConfig, load_config
from controller.sim.world import SimulatedWorld

REFERENCE = Path(__file__).resolve().parents[1] / "tests" / "support" / "data" / "reference_live_pairs.json"
FEATURES = ("speed_cm_s", "wall_distance_cm", "heading_change_deg")
TARGETS = (1.5, 1.2, 0.6)
GYM_GUPPY = (3.1, 1.8, 2.3)


def features(positions: np.ndarray, orientations: np.ndarray, rate_hz: float, half_cm: float = 50.0):
    """(speed, wall distance, heading change) of one fish: positions (T, 2) cm, orientations (T, 2) unit."""
    p = positions.astype(float)
    o = orientations.astype(float)
    speed = np.linalg.norm(np.diff(p, axis=0), axis=1) * rate_hz
    wall = np.min(half_cm - np.abs(p), axis=1)
    a = np.arctan2(o[:, 1], o[:, 0])
    dh = np.degrees((np.diff(a) + np.pi) % (2 * np.pi) - np.pi)
    return speed, wall, dh


def real_tracks(folder: Path) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    """Per file, the list of (positions, orientations) of its fish."""
    out = []
    for f in sorted(folder.glob("*.hdf5")):
        with h5py.File(f, "r") as h:
            fish = []
            for name, ent in h["entities"].items():
                if ent.attrs.get("category", b"fish") in ("fish", b"fish"):
                    fish.append((ent["positions"][:], ent["orientations"][:]))
            out.append(fish)
    return out


def simulate_pair(cfg: TanksideConfig, seed: int, duration_s: float) -> list[tuple[np.ndarray, np.ndarray]]:
    world = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=2, with_robot=False, fish_in_box=False)
    n = int(round(duration_s / cfg.dt_s))
    pos = np.empty((n, 2, 2))
    ori = np.empty((n, 2, 2))
    fish = world.fish
    for t in range(n):
        for i, f in enumerate(fish):
            pos[t, i, 0] = f.x_cm
            pos[t, i, 1] = f.y_cm
            ori[t, i, 0] = np.cos(f.body_heading_rad)
            ori[t, i, 1] = np.sin(f.body_heading_rad)
        world.advance()
    return [(pos[:, i], ori[:, i]) for i in range(2)]


def pooled(tracks, rate_hz: float):
    cols = [[], [], []]
    for fish in tracks:
        for p, o in fish:
            for c, v in zip(cols, features(p, o, rate_hz)):
                c.append(v)
    return [np.concatenate(c) for c in cols]


def distances(a, b) -> list[float]:
    return [float(wasserstein_distance(x, y)) for x, y in zip(a, b)]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=None, help="a folder of real live-pair tracks (default: the reference)")
    ap.add_argument("--batches", type=int, default=3, help="independent batches of simulated recordings")
    ap.add_argument("--duration", type=float, default=360.0)
    ap.add_argument("--config", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.data is not None and not args.data.is_dir():
        ap.error(f"--data {args.data}: no such folder (give a folder of live-pair track files)")
    cfg = load_config(args.config)
    rate = cfg.protocol.control_rate_hz
    if args.data is not None:
        real = real_tracks(args.data)
        real_f = pooled(real, rate)
        # floor: two halves of the real data (alternate recordings; and first vs second half of each recording)
        floor_files = distances(pooled(real[0::2], rate), pooled(real[1::2], rate))
        first = [[(p[: len(p) // 2], o[: len(o) // 2]) for p, o in fish] for fish in real]
        second = [[(p[len(p) // 2:], o[len(o) // 2:]) for p, o in fish] for fish in real]
        floor_time = distances(pooled(first, rate), pooled(second, rate))
        n_real, n_fish = len(real), sum(len(f) for f in real)
    else:
        ref = json.loads(REFERENCE.read_text())
        keys = ("speed", "wall_distance", "heading_change")  # the order of FEATURES
        real_f = [np.asarray(ref["quantities"][k]["quantiles"]) for k in keys]
        floor_files = [ref["floor_wasserstein"]["alternate_files"][k] for k in keys]
        floor_time = [ref["floor_wasserstein"]["first_vs_second_half"][k] for k in keys]
        n_real = len(ref["files"])
        n_fish = sum(sum(c == "fish" for _, c in f["entities"]) for f in ref["files"])
    print(f"real data: {n_real} recordings, {n_fish} fish" + ("" if args.data else f" (the reference {REFERENCE.name})"))
    print("real percentiles 10/50/90:",
          "  ".join(f"{n} {np.percentile(v, [10, 50, 90]).round(2).tolist()}" for n, v in zip(FEATURES, real_f)))
    rows = []
    all_sims = []
    t0 = time.perf_counter()
    for b in range(args.batches):
        sims = [simulate_pair(cfg, 1000 * b + k, args.duration) for k in range(n_real)]
        all_sims += sims
        sim_f = pooled(sims, rate)
        rows.append(distances(sim_f, real_f))
        print(f"batch {b} (seeds {1000 * b}..{1000 * b + n_real - 1}): "
              + "  ".join(f"{n} W={w:.3f}" for n, w in zip(FEATURES, rows[-1]))
              + "   sim percentiles 10/50/90: "
              + "  ".join(f"{np.percentile(v, [10, 50, 90]).round(2).tolist()}" for v in sim_f))
    elapsed = time.perf_counter() - t0
    mean = np.mean(rows, axis=0)
    worst = np.max(rows, axis=0)
    print()
    print(f"{'feature':22s} {'sim W mean':>10s} {'sim W max':>10s} {'target':>7s} {'floor(files)':>12s} "
          f"{'floor(time)':>11s} {'gym-guppy':>9s}")
    all_w = distances(pooled(all_sims, rate), real_f)
    for i, n in enumerate(FEATURES):
        print(f"{n:22s} {mean[i]:10.3f} {worst[i]:10.3f} {TARGETS[i]:7.2f} {floor_files[i]:12.3f} "
              f"{floor_time[i]:11.3f} {GYM_GUPPY[i]:9.2f}")
    good = sum(all(r[i] <= TARGETS[i] for i in range(3)) for r in rows)
    print(f"all {len(all_sims)} simulated pairs pooled: " + "  ".join(f"{n} W={w:.3f}" for n, w in zip(FEATURES, all_w)))
    print(f"simulated {args.batches * n_real} pair recordings of {args.duration:.0f} s in {elapsed:.1f} s; "
          f"batches meeting all three targets: {good} of {len(rows)}; mean over batches meets them: "
          f"{all(mean[i] <= TARGETS[i] for i in range(3))}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
