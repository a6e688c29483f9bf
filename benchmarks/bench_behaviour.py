"""Benchmark: the per-step cost of the behaviour (Behaviour.step, which runs ScoreState and the carefulness
policy) over a scripted 10-minute trial (15 000 steps), each mode, against baselines measured in the same
run: a bare loop over the same pose arrays, and ScoreState.update alone. Also the offline score_arrays.

The cost of the behaviour's one inlined formula (AdaptiveCarefulness.update, a copy of
metrics.carefulness_integrator): the competent step is timed again with a policy whose update calls
carefulness_integrator itself, and the difference is printed.

Target: Behaviour.step + metrics < 15 us per step. Times are CPU time of this process (time.process_time),
so that other jobs on the machine disturb them less; best of --repeat runs.

    .venv/bin/python benchmarks/bench_behaviour.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller.behaviour import MODES, Behaviour
from controller.behaviour.carefulness import AdaptiveCarefulness
from controller.config import TanksideConfig
from controller.geometry import Tank
from controller.metrics import ScoreState, carefulness_update_function, score_arrays
from controller.world import Pose

N_STEPS = 15_000


def scripted_poses(n: int, seed: int = 0) -> tuple[list[Pose], list[Pose]]:
    """A fish wandering inside the tank and a robot that trails it at a varying distance (every phase occurs)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.04
    fx = 35 * np.sin(t / 9.0) + rng.normal(0, 0.3, n)
    fy = 35 * np.sin(t / 13.0 + 1.0) + rng.normal(0, 0.3, n)
    gap = 10 + 25 * (0.5 + 0.5 * np.sin(t / 7.0))  # 10 .. 35 cm
    rx = np.clip(fx + gap * np.cos(t / 5.0), -45, 45)
    ry = np.clip(fy + gap * np.sin(t / 5.0), -45, 45)
    heading = np.arctan2(np.gradient(fy), np.gradient(fx))
    fish = [Pose(float(a), float(b), float(h)) for a, b, h in zip(fx, fy, heading)]
    robot = [Pose(float(a), float(b), 0.0) for a, b in zip(rx, ry)]
    return fish, robot


def bench_bare(fish, robot, dt) -> float:
    t0 = time.process_time()
    acc = 0.0
    for k in range(len(fish)):
        f = fish[k]
        r = robot[k]
        acc += f.x_cm - r.x_cm + k * dt
    return time.process_time() - t0


def bench_scores(cfg, fish, robot, dt) -> float:
    s = ScoreState(cfg.metrics, dt)
    upd = s.update
    t0 = time.process_time()
    for k in range(len(fish)):
        f = fish[k]
        r = robot[k]
        upd(f.x_cm, f.y_cm, r.x_cm, r.y_cm)
    return time.process_time() - t0


class CarefulnessViaFunction(AdaptiveCarefulness):
    """The competent policy with its update through metrics.carefulness_integrator (no inlined copy)."""

    __slots__ = ("_formula",)

    def __init__(self, cfg, dt_s):
        super().__init__(cfg, dt_s)
        self._formula = carefulness_update_function(cfg.form)

    def update(self, avoidance: float) -> float:
        self.value = a = self._formula(self.value, avoidance, self._eta, self._base, self._dt, self._sign)
        return a


def bench_behaviour(cfg, tank, mode, fish, robot, dt, via_function: bool = False) -> tuple[float, dict]:
    b = Behaviour(cfg, mode, np.random.default_rng(1), tank)
    if via_function:
        b.policy = CarefulnessViaFunction(cfg.carefulness, dt)
    b.start_trial(0.0)
    step = b.step
    phases = {}
    t0 = time.process_time()
    for k in range(len(fish)):
        d = step(fish[k], robot[k], k * dt)
        if d.events:
            for e in d.events:
                if e.type == "phase":
                    phases[e.text.split(":")[0]] = phases.get(e.text.split(":")[0], 0) + 1
    return time.process_time() - t0, phases


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cfg = TanksideConfig()
    tank = Tank.from_config(cfg.tank)
    dt = cfg.dt_s
    fish, robot = scripted_poses(N_STEPS)
    us = 1e6 / N_STEPS

    bare = min(bench_bare(fish, robot, dt) for _ in range(args.repeat))
    scores = min(bench_scores(cfg, fish, robot, dt) for _ in range(args.repeat))
    print(f"{N_STEPS} scripted steps, best of {args.repeat}")
    print(f"  baseline bare loop over the poses : {bare * us:7.2f} us/step")
    print(f"  ScoreState.update alone           : {scores * us:7.2f} us/step   ({scores / bare:5.1f} x baseline)")
    worst = 0.0
    by_mode = {}
    for mode in MODES:
        runs = [bench_behaviour(cfg, tank, mode, fish, robot, dt) for _ in range(args.repeat)]
        t = min(r[0] for r in runs)
        by_mode[mode] = t
        worst = max(worst, t)
        changes = ", ".join(f"{k} x{v}" for k, v in sorted(runs[0][1].items()))
        print(f"  Behaviour.step ({mode:9s})       : {t * us:7.2f} us/step   ({t / bare:5.1f} x baseline)  [{changes}]")
    t_fn = min(bench_behaviour(cfg, tank, "competent", fish, robot, dt, via_function=True)[0]
               for _ in range(args.repeat))
    saved = t_fn - by_mode["competent"]
    print(f"  competent, update not inlined     : {t_fn * us:7.2f} us/step   ({t_fn / bare:5.1f} x baseline)  "
          f"[carefulness_integrator called; the inlined copy saves {saved * us:.2f} us/step]")
    fx = np.array([[p.x_cm, p.y_cm] for p in fish])
    rx = np.array([[p.x_cm, p.y_cm] for p in robot])
    t_arr = min(_timed(lambda: score_arrays(fx, rx, cfg.metrics, dt)) for _ in range(args.repeat))
    print(f"  score_arrays over the whole trial : {t_arr * 1e3:7.2f} ms")
    per_step = worst * us
    print(f"worst mode: {per_step:.2f} us/step (target < 15 us: {'met' if per_step < 15 else 'NOT met'}); "
          f"a 10-minute trial's behaviour costs {worst * 1e3:.1f} ms = {600.0 / worst:,.0f} x real time")


def _timed(fn) -> float:
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


if __name__ == "__main__":
    main()
