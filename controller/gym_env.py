"""The simulated tank as a Gymnasium environment, to train a leader (docs/leaders.md "Training a leader").

    import gymnasium, controller.gym_env          # importing registers the environment
    env = gymnasium.make("Tankside/LeadGuppy-v0")

One episode is one trial of ``tankside simulate`` (controller.loop.TrialRun on controller.sim.world.SimulatedWorld:
the simulated guppy of the population's seed and the simulated robot): ``reset(seed=s)`` builds the trial of seed
``s`` and runs the protocol up to the trial stage (acclimatisation, the door, milling until the fish has left the
start box; docs/method.md §2); each ``step(action)`` is one control step (25 Hz) of the trial stage in which the
action is the leader's command.

- action: the robot's next target ``(x_cm, y_cm)`` in tank coordinates (docs/method.md §1), a Box of the tank;
  it passes the same checks as every leader's (clamped ``robot.target_margin_cm`` inside the walls, the lead
  speed cap, controller/leaders.py).
- observation: the leader's LeaderObservation as a vector (:func:`observation_vector`, ``OBSERVATION_FIELDS``).
- reward: the follow score of the step (docs/method.md §3), or ``reward_fn(record)`` of the step's StepRow.
- terminated when the trial ends (its duration, docs/method.md §2); never truncated by the environment.

The environment's leader is an ordinary Leader (:class:`_ActionLeader`), so what is trained here runs as a
plug-in unchanged: wrap the policy in a class with ``step(obs) -> Command(policy(observation_vector(obs)))``.
"""

from __future__ import annotations

import math
from typing import Any, Callable

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from controller.config import TanksideConfig, load_config
from controller.leaders import Command, LeaderObservation, make_observation
from controller.trial_log import Stage, StepRow

ENV_ID = "Tankside/LeadGuppy-v0"
STAGES = ("acclimatisation", "emergence", "trial", "ended")
OBSERVATION_FIELDS = ("trial_time_s", "dt_s", "stage", "fish_seen", "fish_x_cm", "fish_y_cm", "fish_heading_cos",
                      "fish_heading_sin", "robot_seen", "robot_x_cm", "robot_y_cm", "robot_heading_cos",
                      "robot_heading_sin")


def observation_vector(obs: LeaderObservation) -> np.ndarray:
    """The LeaderObservation as the environment's vector (float32, ``OBSERVATION_FIELDS``): an unseen fish or robot
    gives seen 0 and zeros; headings as cosine and sine (no jump at ±pi)."""
    def part(xy, h):
        if xy is None:
            return [0.0, 0.0, 0.0, 0.0, 0.0]
        hh = 0.0 if h is None or h != h else h
        return [1.0, xy[0], xy[1], math.cos(hh), math.sin(hh)]

    stage = float(STAGES.index(obs.stage)) if obs.stage in STAGES else 0.0
    v = [obs.trial_time_s, obs.dt_s, stage, *part(obs.fish_xy_cm, obs.fish_heading_rad),
         *part(obs.robot_xy_cm, obs.robot_heading_rad)]
    return np.asarray(v, dtype=np.float32)


class _ActionLeader:
    """The environment's leader: drives to the action the agent gave for this step."""

    name = "gym"
    version = "1"

    def __init__(self) -> None:
        self.action: tuple[float, float] | None = None

    def reset(self, seed: int) -> None:
        self.action = None

    def step(self, obs: LeaderObservation) -> Command:
        return Command(self.action, "lead")


class LeadGuppyEnv(gym.Env):
    """See the module's docstring. ``config``: a TanksideConfig (default: the documented defaults) or a dict
    of overrides; ``duration_s``: the trial duration (default protocol.trial_duration_s); ``start_box``: False
    starts each episode in the trial stage at once (faster, not the protocol's trial)."""

    metadata = {"render_modes": []}

    def __init__(self, config: TanksideConfig | dict | None = None, duration_s: float | None = None,
                 reward_fn: Callable[[StepRow], float] | None = None, start_box: bool = True) -> None:
        cfg = config if isinstance(config, TanksideConfig) else load_config(overrides=dict(config or {}))
        if duration_s is not None:
            cfg = load_config(overrides={**_as_overrides(cfg), "protocol": {
                **_as_overrides(cfg).get("protocol", {}), "trial_duration_s": float(duration_s)}})
        self.cfg = cfg
        self.reward_fn = reward_fn
        self.start_box = bool(start_box)
        hw, hh = cfg.tank.width_cm / 2.0, cfg.tank.height_cm / 2.0
        self._half = (hw, hh)
        self.action_space = spaces.Box(np.array([-hw, -hh], np.float32), np.array([hw, hh], np.float32),
                                       dtype=np.float32)
        t_max = float(cfg.protocol.trial_duration_s) + 1.0
        low = np.array([0, 0, 0, 0, -hw, -hh, -1, -1, 0, -hw, -hh, -1, -1], np.float32)
        high = np.array([t_max, 1, 3, 1, hw, hh, 1, 1, 1, hw, hh, 1, 1], np.float32)
        self.observation_space = spaces.Box(low, high, dtype=np.float32)
        self._low, self._high = low, high
        self.run = None
        self.leader = _ActionLeader()

    # -- gymnasium ---------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is None:
            seed = int(self.np_random.integers(0, 2**31 - 1))
        from controller.loop import TrialPlan, TrialRun
        from controller.sim.world import SimulatedWorld

        self._close_run()
        seeds = np.random.SeedSequence(seed).spawn(3)  # as controller.loop.simulated_trial: the same trial
        world = SimulatedWorld(self.cfg, np.random.default_rng(seeds[0]), n_fish=1, with_robot=True,
                               fish_in_box=self.start_box)
        self.leader = _ActionLeader()
        self.run = run = TrialRun(self.cfg, plan=TrialPlan(self.leader.name, seed, use_start_box=self.start_box),
                                  world=world, track_path=None, in_memory=True,
                                  behaviour_rng=np.random.default_rng(seeds[1]), leader=self.leader,
                                  extra_attrs={"world": "simulated", "camera": False})
        while run.stage != Stage.TRIAL and not run.done:  # the protocol up to the trial stage
            run.step()
        return self._observation(), self._info(None)

    def step(self, action):
        run = self.run
        if run is None or run.done:
            raise RuntimeError("the episode has ended: call reset()")
        a = np.asarray(action, dtype=np.float64).reshape(2)
        a = np.clip(a, [-self._half[0], -self._half[1]], [self._half[0], self._half[1]])
        self.leader.action = (float(a[0]), float(a[1]))
        rec = run.step()
        while not run.done and run.stage != Stage.TRIAL:  # the trial ended in this step: its last row
            rec = run.step()
        if self.reward_fn is not None:
            reward = float(self.reward_fn(rec))
        else:
            reward = 0.0 if rec.follow_score != rec.follow_score else float(rec.follow_score)
        terminated = bool(run.done)
        if terminated:
            run.finish()
        return self._observation(), reward, terminated, False, self._info(rec)

    def close(self) -> None:
        self._close_run()

    # -- helpers -----------------------------------------------------------------------------------------
    def _close_run(self) -> None:
        if self.run is not None and not self.run.done:
            self.run.abort("episode left")
        self.run = None

    def leader_observation(self) -> LeaderObservation:
        """The LeaderObservation the leader sees in the next step (as the loop will make it)."""
        run = self.run
        obs = run.world.observe()
        fish = obs.fish[0] if obs.fish else None
        stage = STAGES[int(run.stage)]
        trial_t = run.trial_time_s or 0.0
        return make_observation(run.t_s, run.dt_s, stage, fish, obs.robot, trial_t, *self._half)

    def _observation(self) -> np.ndarray:
        v = observation_vector(self.leader_observation())
        return np.clip(v, self._low, self._high)

    def _info(self, rec: StepRow | None) -> dict[str, Any]:
        run = self.run
        info: dict[str, Any] = {"stage": STAGES[int(run.stage)], "status": str(run.status),
                                "trial_time_s": run.trial_time_s}
        if rec is not None:
            info["follow_score"] = rec.follow_score
            info["avoidance_score"] = rec.avoidance_score
        return info


def _as_overrides(cfg: TanksideConfig) -> dict:
    from controller.config import config_to_dict

    return config_to_dict(cfg)


def _register() -> None:
    if ENV_ID not in gym.registry:
        gym.register(id=ENV_ID, entry_point="controller.gym_env:LeadGuppyEnv")


_register()
