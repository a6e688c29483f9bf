"""Benchmark: one simulated 10-minute trial in Python, as `tankside simulate --mode competent` runs it
(the whole timeline of docs/method.md §2: acclimatisation, emergence, 600 s of trial; a track file), one core.

Target: the trial's steps in under 0.5 s. Printed against baselines measured in the same run, on the
same seeds, alternating:

- the paper's mode through the plug-in leaders' path (``guard_paper_mode``: Observation, StepGuard,
  check_command per step, controller/leaders.py), which the paper's modes took before they were called
  directly; the two must give the same track (checked: the summaries are equal);
- the simulated world alone (guppy + robot, no behaviour, no recording) and a bare Python loop, for
  the same number of steps.

Times are CPU time of this process (time.process_time; the machine is shared), best of --repeat.
``finish`` (closing the file, the summary read back from it) is printed apart.

    .venv/bin/python benchmarks/bench_trial.py [--repeat 5] [--mode competent]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from controller.config import load_config
from controller.loop import simulated_trial
from controller.sim.world import SimulatedWorld


def one_trial(cfg, mode: str, seed: int, path: Path, guarded: bool) -> tuple[float, float, int, dict]:
    run = simulated_trial(cfg, mode, seed, path, guard_paper_mode=guarded)
    t0 = time.process_time()
    step = run.step
    while not run.done:
        step()
    t1 = time.process_time()
    summary = run.finish()
    return t1 - t0, time.process_time() - t1, run.step_index, summary


def world_only(cfg, seed: int, steps: int) -> float:
    world = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=True, fish_in_box=False)
    t0 = time.process_time()
    for _ in range(steps):
        obs = world.observe()
        world.command((obs.fish[0].x_cm, obs.fish[0].y_cm), 10.0)
        world.advance()
    return time.process_time() - t0


def bare_loop(steps: int) -> float:
    t0 = time.process_time()
    x = 0.0
    for i in range(steps):
        x = x * 0.999 + i * 1e-6
    return time.process_time() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--mode", default="competent")
    args = ap.parse_args()
    try:
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    except (AttributeError, OSError):
        pass
    cfg = load_config()
    direct, guarded, finish, steps = [], [], [], 0
    with tempfile.TemporaryDirectory() as tmp:
        one_trial(cfg, args.mode, 1, Path(tmp) / "warm.hdf5", False)  # imports, first-use caches
        same = True
        for r in range(args.repeat):
            seed = 1  # the README's trial
            td, tf, steps_d, sd = one_trial(cfg, args.mode, seed, Path(tmp) / f"d{r}.hdf5", False)
            tg, _, steps_g, sg = one_trial(cfg, args.mode, seed, Path(tmp) / f"g{r}.hdf5", True)
            same = same and steps_d == steps_g and sd == sg
            direct.append(td / steps_d)
            guarded.append(tg / steps_g)
            finish.append(tf)
            steps = steps_d
    d, g = min(direct), min(guarded)
    w = min(world_only(cfg, r, steps) for r in range(args.repeat)) / steps
    b = min(bare_loop(steps) for _ in range(args.repeat)) / steps
    us = 1e6
    print(f"{args.mode}, {steps} steps (the whole timeline; 600 s of trial), best of {args.repeat}, CPU time")
    print(f"paper mode, direct (today)       : {d * us:5.1f} us/step  {d * steps:.3f} s per trial   (target < 0.5 s)")
    print(f"baseline: through the guard      : {g * us:5.1f} us/step  {g * steps:.3f} s per trial   "
          f"(direct / guarded = {d / g:.2f})")
    print(f"same summaries on both paths     : {'yes' if same else 'NO'}")
    print(f"finish (close, summary from file): {min(finish):.3f} s")
    print(f"baseline: world alone            : {w * us:5.1f} us/step  (trial / world = {d / w:.2f})")
    print(f"baseline: bare Python loop       : {b * us:5.2f} us/step  (trial / bare = {d / b:.0f})")


if __name__ == "__main__":
    main()
