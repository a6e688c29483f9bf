"""Per-step cost of the simulated world (docs/method.md §7 robot + docs/method.md §11 guppies) against a bare loop.

Prints microseconds per step of world.command + world.advance + world.observe for 1 fish + robot (the
simulated trial's case), 2 fish without robot (calibration) and 5 fish + robot, and the full 15 000-step
trial's share of the 1 s budget. The baseline is an empty Python loop of the same length, measured in the
same run. Usage:  python benchmarks/bench_sim.py [--steps 15000] [--repeats 3]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from controller.config import TanksideConfig
from controller.geometry import milling_centre
from controller.sim.world import SimulatedWorld


def bare_loop(steps: int) -> float:
    t = time.perf_counter()
    for _ in range(steps):
        pass
    return time.perf_counter() - t


def world_loop(cfg: TanksideConfig, steps: int, n_fish: int, robot: bool, seed: int) -> float:
    w = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=n_fish, with_robot=robot, fish_in_box=False)
    cx, cy = milling_centre(w.tank, cfg.protocol)
    # targets precomputed so that only the world is timed
    targets = [(cx + 10 * math.cos(0.032 * k), cy + 10 * math.sin(0.032 * k)) for k in range(steps)]
    command, advance, observe = w.command, w.advance, w.observe
    t = time.perf_counter()
    for k in range(steps):
        command(targets[k], 16.8)
        advance()
        observe()
    return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=15000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    cfg = TanksideConfig()
    n = args.steps
    base = min(bare_loop(n) for _ in range(args.repeats))
    print(f"bare loop: {base / n * 1e6:.3f} us/step")
    for n_fish, robot in ((1, True), (2, False), (5, True)):
        t = min(world_loop(cfg, n, n_fish, robot, seed) for seed in range(args.repeats))
        label = f"{n_fish} fish{' + robot' if robot else ''}"
        print(f"{label:16s} {t / n * 1e6:7.2f} us/step   {n} steps {t * 1000:7.1f} ms   "
              f"{t / base:6.0f} x bare loop   {n * cfg.dt_s / t:8.0f} x real time   "
              f"{t / 1.0 * 100:5.1f} % of the 1 s trial budget")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
