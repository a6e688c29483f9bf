"""Benchmark: what the Leader interface (controller/leaders.py) costs the paper's modes per control step, against
the baseline of calling the behaviour machine directly, measured in the same run on the same poses.

The poses are a scripted 10-minute trial (15 000 steps: a fish circling the tank's centre, the robot
following it at 8 cm). Baseline: Behaviour.step(fish, robot, t). Through the interface: the loop's path,
make_observation -> StepGuard.call(PaperLeader.step) -> check_command. A plug-in that returns a constant
command is timed through the same path (its own cost ~0). Times are CPU time of this process
(time.process_time), best of --repeat runs. No target: the figures for docs/leaders.md ("Safety").
The control loop takes this path for plug-ins (and for a paper mode with ``guard_paper_mode``); the paper's
modes call the behaviour directly, the baseline here (benchmarks/bench_trial.py times a whole trial both ways).

    .venv/bin/python benchmarks/bench_leaders.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from controller.behaviour import Behaviour
from controller.config import TanksideConfig
from controller.geometry import Tank
from controller.leaders import (Command, PaperLeader, StepGuard, check_command, default_speed_cap_cm_s,
                                make_observation, max_speed_cap_cm_s)
from controller.world import Pose

N_STEPS = 15_000


def poses(dt: float) -> list[tuple[Pose, Pose, float]]:
    out = []
    for i in range(N_STEPS):
        t = i * dt
        a = 0.2 * t
        fish = Pose(20.0 * math.cos(a), 20.0 * math.sin(a), a + math.pi / 2)
        robot = Pose(28.0 * math.cos(a - 0.3), 28.0 * math.sin(a - 0.3), a + math.pi / 2)
        out.append((fish, robot, t))
    return out


def direct(cfg, tank, steps) -> float:
    b = Behaviour(cfg, "competent", np.random.default_rng(1), tank)
    b.start_trial(0.0)
    step = b.step
    t0 = time.process_time()
    for fish, robot, t in steps:
        step(fish, robot, t)
    return time.process_time() - t0


def through_interface(cfg, tank, steps, leader=None) -> float:
    if leader is None:
        b = Behaviour(cfg, "competent", np.random.default_rng(1), tank)
        b.start_trial(0.0)
        leader = PaperLeader("competent", b)
    guard = StepGuard()
    dt = cfg.dt_s
    hw, hh = tank.half_width_cm, tank.half_height_cm
    margin = cfg.robot.target_margin_cm
    cap0, cap_max = default_speed_cap_cm_s(cfg), max_speed_cap_cm_s(cfg)
    step = leader.step
    t0 = time.process_time()
    for fish, robot, t in steps:
        obs = make_observation(t, dt, "trial", fish, robot, t, hw, hh)
        cmd, problem = guard.call(step, obs)
        check_command(cmd, hw, hh, margin, cap0, cap_max)
    return time.process_time() - t0


class Constant:
    name = "constant"
    _cmd = Command((0.0, 0.0), "lead")

    def reset(self, seed):
        pass

    def step(self, obs):
        return self._cmd


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=5)
    a = p.parse_args()
    cfg = TanksideConfig()
    tank = Tank.from_config(cfg.tank)
    steps = poses(cfg.dt_s)
    base = min(direct(cfg, tank, steps) for _ in range(a.repeat))
    paper = min(through_interface(cfg, tank, steps) for _ in range(a.repeat))
    const = min(through_interface(cfg, tank, steps, Constant()) for _ in range(a.repeat))
    us = 1e6 / N_STEPS
    print(f"Behaviour.step directly (baseline):         {base * us:6.2f} us/step")
    print(f"competent through the Leader interface:    {paper * us:6.2f} us/step  "
          f"(+{(paper - base) * us:.2f} us, x{paper / base:.2f} of the baseline)")
    print(f"a constant plug-in through the interface:  {const * us:6.2f} us/step  (the interface alone)")


if __name__ == "__main__":
    main()
