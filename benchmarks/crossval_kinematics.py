"""Cross-validation of the simulated guppy's kinematics over the live pairs (docs/guppy-model.md).

The real live-pair recordings (--data DIR) are split in two halves of files. For each way round,
the swimming parameters are fitted on one half (coordinate descent from the defaults, scoring
sum(W_i / target_i) of speed, wall distance and heading change per step against that half) and the
Wasserstein distances of the fitted model are reported on the other half, beside the floor: the distance
between the two real halves themselves. A model that matches one half perfectly is, on the other half,
about as far as the floor; a held-out distance below the floor means the model lies between the halves.

  python benchmarks/crossval_kinematics.py [--split alternate|blocks] [--rounds 2] [--batches 2]

Targets: held-out speed <= 1.2 cm/s, wall distance <= 1.0 cm, heading change <= 0.5 deg/step.
The simulated recordings use seeds disjoint between fitting (1000 b + k) and reporting (500000 + ...).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from calibrate_guppy import FEATURES, distances, pooled, real_tracks, simulate_pair  # noqa: E402
from controller.config import config_from_dict, config_to_dict, load_config  # noqa: E402

TARGETS = (1.2, 1.0, 0.5)
# the real recordings, when the checkout sits beside them (otherwise pass --data DIR)
DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "live-pairs"
# the swimming parameters fitted (multiplicative steps); the response to the replica is not involved here
PARAMS = (
    "kick_speed_median_cm_s",
    "kick_speed_fish_log_sd",
    "rest_probability_mean",
    "thigmotaxis_gamma",
    "thigmotaxis_distance_cm",
    "wall_gamma",
    "noise_gamma",
    "turn_spread_s",
    "wobble_rest_rad",
    "wobble_per_cm_s_rad",
)
RATE_HZ = 25.0


def _pair(args: tuple[dict, int, float]):
    cfg_dict, seed, duration = args
    return simulate_pair(config_from_dict(cfg_dict), seed, duration)


def simulated(pool, cfg, seeds, duration):
    d = config_to_dict(cfg)
    return list(pool.map(_pair, [(d, s, duration) for s in seeds]))


def with_params(cfg, params: dict):
    d = config_to_dict(cfg)
    d["guppy"] = {**d["guppy"], **params}
    return config_from_dict(d)


def score(w) -> float:
    return float(sum(x / t for x, t in zip(w, TARGETS)))


def fit(pool, cfg, real_f, n_pairs: int, batches: int, rounds: int, duration: float, log) -> dict:
    """Coordinate descent on sum(W_i / target_i) against ``real_f`` (pooled features of the fitting half)."""
    seeds = [1000 * b + k for b in range(batches) for k in range(n_pairs)]
    params = {k: getattr(cfg.guppy, k) for k in PARAMS}

    def evaluate(p):
        return score(distances(pooled(simulated(pool, with_params(cfg, p), seeds, duration), RATE_HZ), real_f))

    best = evaluate(params)
    log(f"  start {best:.3f}")
    for step in [1.25, 1.1][:rounds]:
        for k in PARAMS:
            for f in (step, 1 / step):
                cand = {**params, k: params[k] * f}
                if k == "rest_probability_mean" and cand[k] >= 0.9:
                    continue
                s = evaluate(cand)
                if s < best:
                    best, params = s, cand
                    log(f"  {k} x{f:.2f} -> {best:.3f}")
                    break
    return params


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DATA, help="folder of the real live-pair recordings (.hdf5)")
    ap.add_argument("--split", choices=("alternate", "blocks"), default="alternate",
                    help="alternate files (0,2,4,6 / 1,3,5,7) or the first and last four")
    ap.add_argument("--rounds", type=int, default=2, help="coordinate-descent rounds (steps x1.25, x1.1)")
    ap.add_argument("--batches", type=int, default=2, help="simulated batches (of as many pairs as files)")
    ap.add_argument("--duration", type=float, default=360.0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--config", type=Path)
    ap.add_argument("--quiet", action="store_true")
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        print(f"no real recordings at {args.data}: pass --data DIR (a folder of live-pair .hdf5 files)", file=sys.stderr)
        return 2
    cfg = load_config(args.config)
    real = real_tracks(args.data)
    idx = list(range(len(real)))
    halves = (idx[0::2], idx[1::2]) if args.split == "alternate" else (idx[: len(idx) // 2], idx[len(idx) // 2:])
    feats = [pooled([real[i] for i in h], RATE_HZ) for h in halves]
    floor = distances(feats[0], feats[1])
    log = (lambda s: None) if args.quiet else (lambda s: print(s, flush=True))
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        report_seeds = [500_000 + k for k in range(len(real) * args.batches)]
        default_sims = pooled(simulated(pool, cfg, report_seeds, args.duration), RATE_HZ)
        for way, (fit_h, test_h) in enumerate(((0, 1), (1, 0))):
            log(f"fit on files {halves[fit_h]}, report on {halves[test_h]}")
            params = fit(pool, cfg, feats[fit_h], len(halves[fit_h]), args.batches, args.rounds, args.duration, log)
            sims = pooled(simulated(pool, with_params(cfg, params), report_seeds, args.duration), RATE_HZ)
            rows.append({
                "fit_files": halves[fit_h], "test_files": halves[test_h], "params": params,
                "fitted": distances(sims, feats[fit_h]), "held_out": distances(sims, feats[test_h]),
                "defaults_held_out": distances(default_sims, feats[test_h]),
            })
    print(f"\nsplit: {args.split}; {len(report_seeds)} simulated pairs of {args.duration:.0f} s per report; "
          f"{time.perf_counter() - t0:.0f} s")
    print("| Wasserstein distance | target | floor (real half vs half) | "
          + " | ".join(f"fit {r['fit_files']}: fitted / held out {r['test_files']}" for r in rows)
          + " | defaults on each held-out half |")
    print("| --- " * (4 + len(rows)) + "|")
    for i, name in enumerate(FEATURES):
        print(f"| {name} | {TARGETS[i]} | {floor[i]:.2f} | "
              + " | ".join(f"{r['fitted'][i]:.2f} / {r['held_out'][i]:.2f}" for r in rows)
              + " | " + " / ".join(f"{r['defaults_held_out'][i]:.2f}" for r in rows) + " |")
    for r in rows:
        print("fitted on", r["fit_files"], json.dumps({k: round(v, 4) for k, v in r["params"].items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
