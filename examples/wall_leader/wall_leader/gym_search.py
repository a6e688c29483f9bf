"""Search a leader in the Gymnasium environment of the simulated tank, then run it as a plug-in
(docs/leaders.md "Training a leader").

The policy drives to a point ``ahead_cm`` in front of the fish along its heading (negative: behind it). The search
tries each candidate ``ahead_cm`` on the same seeded episodes of ``Tankside/LeadGuppy-v0`` and keeps the one with
the highest mean return (the summed follow score, docs/method.md §3). ``AheadLeader`` is that policy behind the
Leader interface, through the same observation vector the environment gives:

    python -m wall_leader.gym_search --candidates=-10,0,10,20 --seeds 1,2 --duration 60
    tankside insilico --leader wall_leader.gym_search:AheadLeader --trials 20
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from controller.leaders import Command, LeaderObservation

FIELDS = None  # filled on first use from controller.gym_env.OBSERVATION_FIELDS


def ahead_policy(vec: np.ndarray, ahead_cm: float) -> np.ndarray | None:
    """The target for one observation vector (controller.gym_env.observation_vector), or None while unseen."""
    global FIELDS
    if FIELDS is None:
        from controller.gym_env import OBSERVATION_FIELDS

        FIELDS = {name: i for i, name in enumerate(OBSERVATION_FIELDS)}
    f = FIELDS
    if vec[f["fish_seen"]] < 0.5:
        return None
    x = vec[f["fish_x_cm"]] + ahead_cm * vec[f["fish_heading_cos"]]
    y = vec[f["fish_y_cm"]] + ahead_cm * vec[f["fish_heading_sin"]]
    return np.array([x, y], dtype=np.float32)


def episode_return(env, ahead_cm: float, seed: int) -> float:
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        target = ahead_policy(obs, ahead_cm)
        if target is None:  # hold where the robot is
            target = obs[[9, 10]]
        obs, reward, done, _, _ = env.step(np.clip(target, env.action_space.low, env.action_space.high))
        total += reward
    return total


def search(candidates: list[float], seeds: list[int], duration_s: float = 60.0) -> dict:
    """Every candidate on every seed; {"returns": {ahead_cm: [return per seed]}, "best_ahead_cm", "best_mean"}."""
    import gymnasium

    import controller.gym_env  # noqa: F401 - registers Tankside/LeadGuppy-v0

    env = gymnasium.make("Tankside/LeadGuppy-v0", duration_s=duration_s)
    try:
        returns = {float(c): [episode_return(env.unwrapped, float(c), s) for s in seeds] for c in candidates}
    finally:
        env.close()
    best = max(returns, key=lambda c: float(np.mean(returns[c])))
    return {"returns": returns, "best_ahead_cm": best, "best_mean": float(np.mean(returns[best]))}


class AheadLeader:
    """The searched policy as a plug-in leader. ``ahead_cm`` from TANKSIDE_AHEAD_CM (what the search printed),
    default 10 cm."""

    name = "ahead"
    version = "0.1.0"

    def __init__(self) -> None:
        self.ahead_cm = float(os.environ.get("TANKSIDE_AHEAD_CM", "10"))

    def reset(self, seed: int) -> None:
        pass

    def step(self, obs: LeaderObservation) -> Command:
        from controller.gym_env import observation_vector

        target = ahead_policy(observation_vector(obs), self.ahead_cm)
        if target is None:
            return Command(None, "idle")
        hw, hh = obs.tank_half_width_cm, obs.tank_half_height_cm
        return Command((float(np.clip(target[0], -hw, hw)), float(np.clip(target[1], -hh, hh))), "lead")


def main() -> None:
    p = argparse.ArgumentParser(description="search ahead_cm in Tankside/LeadGuppy-v0")
    p.add_argument("--candidates", default="-10,0,10,20")
    p.add_argument("--seeds", default="1,2")
    p.add_argument("--duration", type=float, default=60.0)
    a = p.parse_args()
    result = search([float(c) for c in a.candidates.split(",")], [int(s) for s in a.seeds.split(",")], a.duration)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
