"""The Gymnasium environment of the simulated tank (controller/gym_env.py, docs/leaders.md "Training a leader"):
registered on import, passes gymnasium's env_checker, seeded resets reproduce the trial of `tankside simulate`,
the reward is the step's follow score, and a policy searched in it runs as a plug-in leader."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import controller.gym_env as gym_env
from controller.config import load_config
from controller.insilico import TrialSpec, run_trial
from controller.leaders import ENV_VAR
from controller.loop import simulated_trial
from controller.trial_log import Stage


def test_registered_and_passes_the_checker():
    assert gym_env.ENV_ID in gymnasium.registry
    env = gymnasium.make(gym_env.ENV_ID, duration_s=10.0)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=1)
    assert env.observation_space.contains(obs) and info["stage"] == "trial"
    assert obs.shape == (len(gym_env.OBSERVATION_FIELDS),)
    env.close()


def test_seeded_resets_reproduce_the_simulated_trial():
    env = gym_env.LeadGuppyEnv(duration_s=10.0)
    first, _ = env.reset(seed=7)
    # the same fish at the start of the trial stage as `tankside simulate --seed 7` (any leader mills alike)
    run = simulated_trial(env.cfg, "competent", 7, None, in_memory=True)
    while run.stage != Stage.TRIAL:
        run.step()
    fish = run.world.observe().fish[0]
    f = {n: i for i, n in enumerate(gym_env.OBSERVATION_FIELDS)}
    assert first[f["fish_x_cm"]] == pytest.approx(fish.x_cm, abs=1e-4)
    assert first[f["fish_y_cm"]] == pytest.approx(fish.y_cm, abs=1e-4)
    run.abort()
    actions = np.random.default_rng(0).uniform(-40, 40, size=(250, 2)).astype(np.float32)

    def episode():
        obs, _ = env.reset(seed=7)
        out, done, rewards = [obs], False, []
        for a in actions:
            obs, r, done, trunc, info = env.step(a)
            out.append(obs)
            rewards.append(r)
            if done:
                break
        return np.array(out), np.array(rewards), done, info

    o1, r1, done1, info = episode()
    o2, r2, _, _ = episode()
    assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
    assert done1 and info["status"] == "completed" and len(r1) == 250  # 10 s at 25 Hz
    # the reward is the follow score of docs/method.md §3, kept as the trial's column
    assert np.all((r1 >= 0) & (r1 <= 1)) and r1.max() > 0
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(actions[0])


def test_reward_can_be_configured():
    env = gym_env.LeadGuppyEnv(duration_s=2.0, reward_fn=lambda rec: -rec.avoidance_score)
    env.reset(seed=2)
    _, r, _, _, info = env.step(np.zeros(2, np.float32))
    assert r == pytest.approx(-info["avoidance_score"])


def test_a_policy_searched_in_the_environment_runs_as_a_leader(monkeypatch):
    from wall_leader import gym_search  # examples/wall_leader, installed by scripts/setup

    result = gym_search.search([0.0, 20.0], [1], duration_s=20.0)
    means = {c: np.mean(v) for c, v in result["returns"].items()}
    assert result["best_ahead_cm"] == max(means, key=means.get)
    assert gym_search.search([0.0, 20.0], [1], duration_s=20.0) == result  # seeded: the same returns
    monkeypatch.setenv(ENV_VAR, "wall_leader.gym_search:AheadLeader")
    monkeypatch.setenv("TANKSIDE_AHEAD_CM", str(result["best_ahead_cm"]))
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 20.0}})
    summary = run_trial(cfg, TrialSpec(0, "ahead", 1, None))
    assert summary["mode"] == "ahead" and summary["status"] == "completed"
