"""The simulated guppy's welcome (docs/method.md §11, docs/guppy-model.md "Welcome"): the formula by hand, the
kick it gives a fish outside a bout, and a fish at ease swimming up to a slow replica that crosses in front of it
(and not to one that faces away from it, as a leading replica does)."""

from __future__ import annotations

import numpy as np
import pytest

from controller.config import TanksideConfig
from controller.sim.guppy_formulas import welcome
from controller.sim.population import draw_traits
from controller.sim.replica_following import replica_attraction
from controller.sim.world import SimulatedWorld

CFG = TanksideConfig()
DT = CFG.dt_s


# -- the formula, hand-worked ----------------------------------------------------------------------
def test_welcome_by_hand():
    # (1 - 0.2) (1 - 0.5)^2 * (1 - 3 / 10) * (1 - 0.6)^2 = 0.8 * 0.25 * 0.7 * 0.16 = 0.0224
    assert welcome(0.2, 0.5, 2.0, 3.0, 10.0, 0.6, 2.0) == pytest.approx(0.0224)
    # the facing's sign does not matter: a replica facing away welcomes as little as one facing the fish
    assert welcome(0.2, 0.5, 2.0, 3.0, 10.0, -0.6, 2.0) == pytest.approx(0.0224)
    # crossing power 0: any direction, (0.8 * 0.25 * 0.7 = 0.14)
    assert welcome(0.2, 0.5, 2.0, 3.0, 10.0, 1.0, 0.0) == pytest.approx(0.14)
    # unease power 0: the wariness alone, 0.8 * 0.7 = 0.56
    assert welcome(0.2, 0.5, 0.0, 3.0, 10.0, 0.0, 2.0) == pytest.approx(0.56)
    # off (welcome speed 0), a replica at or above the welcome speed, one facing straight at the fish: nothing
    assert welcome(0.0, 0.0, 1.0, 3.0, 0.0, 0.0, 2.0) == 0.0
    assert welcome(0.0, 0.0, 1.0, 10.0, 10.0, 0.0, 2.0) == 0.0
    assert welcome(0.0, 0.0, 1.0, 12.0, 10.0, 0.0, 2.0) == 0.0
    assert welcome(0.0, 0.0, 1.0, 3.0, 10.0, 1.0, 2.0) == 0.0


def _attraction(welcome_now: float, psi: float, v0: float = 2.0, resting: bool = True):
    """replica_attraction for a fish 25 cm from the replica, outside a bout, interest 0.1, keeping distance
    7 + 4 * 0.9 = 10.6 cm (so it is beyond it), welcome gain 2 and welcome kick 20 cm/s."""
    return replica_attraction(0.0, v0, 25.0, psi, 0.1, 3.0, 0.0, 0.0, 0.0, 5.0, False, resting, True, 7.0, 4.0,
                              0.2, 8.0, 1.0, 0.5, 0.1, 40.0, 0.2, 15.0, 0.9, welcome_now, 2.0, 20.0)


def test_a_welcome_raises_the_kick_towards_a_replica_ahead_and_wakes_the_fish():
    # w = 0.5: the kick is raised to 20 * 0.5 = 10 cm/s and the (frozen) fish wakes
    _, v0, wake = _attraction(0.5, 0.3)
    assert v0 == pytest.approx(10.0) and wake
    # no welcome: the kick stays, the fish keeps still
    _, v0, wake = _attraction(0.0, 0.3)
    assert v0 == pytest.approx(2.0) and not wake
    # a kick already faster than 20 w stays as it is
    _, v0, _ = _attraction(0.5, 0.3, v0=12.0, resting=False)
    assert v0 == pytest.approx(12.0)
    # the replica behind the fish (cos psi < 0): the welcome turns the fish (the pull) but does not speed it up
    turn_w, v0, wake = _attraction(0.5, 2.5)
    turn_0, _, _ = _attraction(0.0, 2.5)
    assert v0 == pytest.approx(2.0) and not wake
    assert abs(turn_w) > abs(turn_0)


# -- a fish at ease and a slow replica -------------------------------------------------------------
def _closest(robot_heading_rad: float, seconds: float, seed: int, **guppy) -> float:
    """A calm fish (no unease, no escapes, no bouts) starting 25 cm from a replica at the origin that creeps
    along +x at 3 cm/s (held in place, so only the fish moves); the closest it came within ``seconds``."""
    cfg = TanksideConfig(guppy={**CFG.guppy.model_dump(), "unease_initial": 0.0, "unease_gain_per_s": 0.0,
                                "escape_rate_per_s": 0.0, "zone_escape_rate_per_s": 0.0,
                                "follow_start_rate_per_s": 0.0, **guppy})
    traits = [draw_traits(cfg.guppy, np.random.default_rng(seed), boldness=0.5)]
    w = SimulatedWorld(cfg, np.random.default_rng(seed), n_fish=1, with_robot=False, fish_in_box=False,
                       traits=traits)
    f = w.fish[0]
    f.free_since_s = f.t_s
    f.x_cm, f.y_cm, f.heading_rad = 0.0, 25.0, 0.0
    closest = 25.0
    for _ in range(int(round(seconds / DT))):
        f.step(True, 0.0, 0.0, 3.0, 0.0, robot_heading_rad)
        closest = min(closest, float(np.hypot(f.x_cm, f.y_cm)))
    return closest


WELCOME = {"welcome_speed_cm_s": 10.0, "welcome_gain": 3.0, "welcome_kick_speed_cm_s": 20.0,
           "welcome_unease_power": 1.0, "welcome_crossing_power": 2.0}


def test_a_calm_fish_swims_up_to_a_slow_replica_crossing_in_front_of_it():
    seeds = range(12)
    off = np.median([_closest(0.0, 4.0, s) for s in seeds])
    on = np.median([_closest(0.0, 4.0, s, **WELCOME) for s in seeds])
    # the replica heads +x, the fish lies at +y: it crosses in front of the fish (facing 0)
    assert on < 12.0 < off


def test_a_replica_facing_away_does_not_welcome():
    # the replica heads -y, away from the fish (facing -1 at the start), as a leading replica does: the fish
    # comes about as close as without a welcome, and much less close than to the replica crossing in front of it
    seeds = range(12)
    off = np.median([_closest(-np.pi / 2, 4.0, s) for s in seeds])
    away = np.median([_closest(-np.pi / 2, 4.0, s, **WELCOME) for s in seeds])
    crossing = np.median([_closest(0.0, 4.0, s, **WELCOME) for s in seeds])
    assert away == pytest.approx(off, abs=1.5)
    assert away > crossing + 4.0
