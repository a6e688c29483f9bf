"""Benchmark: a whole simulated 10-minute trial at pose level (no camera), one core.

Target: 15 000 steps in under 1 s, i.e. at least 600 x real time. Printed with a breakdown
against baselines measured in the same run: the simulated world alone (guppy + robot, no behaviour, no
recording) and a bare Python loop of the same length.

    .venv/bin/python benchmarks/bench_trial.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from controller.config import load_config
from controller.loop import TrialPlan, TrialRun
from controller.sim.world import SimulatedWorld


def one_trial(cfg, seed: int, path: Path) -> tuple[float, int]:
    world = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=False)
    run = TrialRun(cfg, plan=TrialPlan("competent", seed, use_start_box=False), world=world, track_path=path,
                   behaviour_rng=np.random.default_rng(seed + 1))
    t0 = time.perf_counter()
    step = run.step
    while not run.done:
        step()
    run.writer.close()
    return time.perf_counter() - t0, run.step_index


def world_only(cfg, seed: int, steps: int) -> float:
    world = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=False)
    t0 = time.perf_counter()
    for _ in range(steps):
        obs = world.observe()
        world.command((obs.fish[0].x_cm, obs.fish[0].y_cm), 10.0)
        world.advance()
    return time.perf_counter() - t0


def bare_loop(steps: int) -> float:
    t0 = time.perf_counter()
    x = 0.0
    for i in range(steps):
        x = x * 0.999 + i * 1e-6
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    except (AttributeError, OSError):
        pass
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 600.0}})
    with tempfile.TemporaryDirectory() as tmp:
        times = []
        for r in range(args.repeat):
            dt, steps = one_trial(cfg, r, Path(tmp) / f"t{r}.hdf5")
            times.append(dt)
    best = min(times)
    w = min(world_only(cfg, r, steps) for r in range(args.repeat))
    b = min(bare_loop(steps) for _ in range(args.repeat))
    trial_s = steps * cfg.dt_s
    print(f"steps per trial             : {steps} ({trial_s:.0f} s of trial time)")
    print(f"whole trial (best of {args.repeat})     : {best:.3f} s  = {best / steps * 1e6:.1f} us/step")
    print(f"real-time factor            : {trial_s / best:.0f} x   (target >= 600 x, i.e. < 1 s)")
    print(f"baseline: world alone       : {w:.3f} s  (trial / world = {best / w:.2f})")
    print(f"baseline: bare Python loop  : {b:.4f} s  (trial / bare = {best / b:.0f})")


if __name__ == "__main__":
    main()
