"""The simulated guppy's unease (docs/method.md §11, docs/guppy-model.md "Unease"): the formulas by hand, a
robot driving at the fish faster than it tolerates unsettles it and a slow one does not, a following fish is not
unsettled, unease lowers the interest, a shy fish leaves the box uneasy and the unease fades once it is out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from controller.config import TanksideConfig
from controller.sim.guppy_formulas import unease_after, unsettling_rate_per_s
from controller.sim.population import draw_traits
from controller.sim.world import SimulatedWorld

CFG = TanksideConfig()
DT = CFG.dt_s


def _cfg(**guppy) -> TanksideConfig:
    return TanksideConfig(guppy={**CFG.guppy.model_dump(), **guppy})


def _free_fish(cfg: TanksideConfig, seed: int = 3, boldness: float = 0.5):
    traits = [draw_traits(cfg.guppy, np.random.default_rng(seed), boldness=boldness)]
    w = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=False, fish_in_box=False,
                       traits=traits)
    f = w.fish[0]
    f.free_since_s = f.t_s
    return f


# -- formulas, hand-worked -------------------------------------------------------------------------
def test_unsettling_rate_and_unease_by_hand():
    # 2 * (10 - 6) / 4 * (1 - 5 / 20) = 1.5 per s
    assert unsettling_rate_per_s(2.0, 10.0, 6.0, 4.0, 5.0, 20.0) == pytest.approx(1.5)
    # no faster than tolerated, or beyond the range: nothing
    assert unsettling_rate_per_s(2.0, 6.0, 6.0, 4.0, 5.0, 20.0) == 0.0
    assert unsettling_rate_per_s(2.0, 10.0, 6.0, 4.0, 20.0, 20.0) == 0.0
    # dU/dt = r (1 - U) over 0.04 s from 0.2 at r = 1.5: 1 - 0.8 exp(-0.06) = 0.246590...
    assert unease_after(0.2, 1.5, 0.04) == pytest.approx(1.0 - 0.8 * math.exp(-0.06))
    assert unease_after(0.2, 0.0, 0.04) == pytest.approx(0.2)
    # however fast the robot, the unease stays below 1 (a plain Euler step would overshoot at r dt > 1)
    assert 0.99 < unease_after(0.5, 500.0, 0.04) < 1.0


# -- the robot unsettles the fish ------------------------------------------------------------------
def _held_fish_under_a_robot(robot_speed_cm_s: float, seconds: float = 2.0, following: bool = False, **guppy):
    """A fish held 8 cm from the robot, the robot coming straight at it at ``robot_speed_cm_s`` (escapes
    off, tolerance 6 cm/s for every fish): the fish after ``seconds``."""
    cfg = _cfg(unease_gain_per_s=2.0, unease_range_cm=20.0, unease_decay_s=600.0, unease_initial=0.0,
               tolerance_shy_cm_s=6.0, tolerance_bold_cm_s=6.0, threat_speed_scale_cm_s=4.0,
               escape_rate_per_s=0.0, zone_escape_rate_per_s=0.0, **guppy)
    f = _free_fish(cfg)
    for _ in range(int(round(seconds / DT))):
        f.x_cm, f.y_cm, f.speed_cm_s, f.kick_left = 8.0, 0.0, 0.0, 100.0  # held in place, no kick
        f.following = following
        f.step(True, 0.0, 0.0, robot_speed_cm_s, 0.0, 0.0)
    return f


def test_a_robot_driving_at_the_fish_faster_than_tolerated_unsettles_it():
    # 10 cm/s at 8 cm: r = 2 * (10 - 6) / 4 * (1 - 8 / 20) = 1.2 per s, so after 2 s U = 1 - exp(-2.4) (the
    # decay over 600 s takes off 0.3 % of it)
    fast = _held_fish_under_a_robot(10.0)
    assert fast.unease == pytest.approx(1.0 - math.exp(-2.4), rel=0.01)
    # slower than tolerated: no unease at all
    assert _held_fish_under_a_robot(5.0).unease == 0.0
    # a fish following the replica is not unsettled by it
    assert _held_fish_under_a_robot(10.0, following=True).unease == 0.0
    # the unease lowers the interest by (1 - U)^p
    calm = _free_fish(_cfg(unease_power=3.0))
    calm.unease = 0.0
    i0 = calm.interest_now()
    calm.unease = 0.5
    assert calm.interest_now() == pytest.approx(i0 * 0.5 ** 3)
    assert calm.calm_now() == pytest.approx((1.0 - calm.wariness) * 0.5 ** 3)


def test_unease_starts_with_shyness_and_fades_only_out_of_the_box():
    cfg = _cfg(unease_initial=0.8, unease_decay_s=30.0)
    traits = [draw_traits(cfg.guppy, np.random.default_rng(4), boldness=0.25)]
    w = SimulatedWorld(cfg, np.random.default_rng(4), n_fish=1, with_robot=False, fish_in_box=True,
                       traits=traits)
    f = w.fish[0]
    assert f.unease == pytest.approx(0.8 * 0.75)  # x (1 - boldness)
    for _ in range(int(10.0 / DT)):  # in the closed box: kept
        w.advance()
    assert f.free_since_s is None and f.unease == pytest.approx(0.6)
    f.free_since_s = f.t_s
    for _ in range(int(30.0 / DT)):  # out: e-fold in 30 s
        f.step(False, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert f.unease == pytest.approx(0.6 * math.exp(-1.0), rel=1e-6)
