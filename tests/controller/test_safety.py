"""controller/safety.py by hand, and the control step holding the robot when tracking is lost too long
or after an emergency stop (TrialRun.step on a scripted world whose replica disappears)."""

from __future__ import annotations

import pytest

from controller.config import load_config
from controller.experimenter import ManualExperimenter
from controller.loop import TrialPlan, TrialRun
from controller.safety import LostTracking, lost_tracking
from tests.support.scripted_world import ScriptedWorld


def test_lost_tracking_holds_after_the_configured_time_and_releases_when_seen():
    s = LostTracking()
    s = lost_tracking(s, False, 2.00, 1.0)  # lost at 2.00 s
    assert s == LostTracking(2.00, False)
    s = lost_tracking(s, False, 2.96, 1.0)  # 0.96 s < 1 s: not yet
    assert s == LostTracking(2.00, False)
    s = lost_tracking(s, False, 3.00, 1.0)  # 3.00 - 2.00 = 1.00 s >= 1 s: hold
    assert s.holding and s.since_s == 2.00
    assert lost_tracking(s, True, 3.04, 1.0) == LostTracking()  # seen again: released at once


class HidingWorld(ScriptedWorld):
    """The replica is not seen between ``hide`` s."""

    def __init__(self, hide: tuple[float, float]):
        super().__init__(lambda t, w: (-40.0, -40.0))  # the fish stays in the box
        self.hide = hide
        self.commands: list[tuple[float, object]] = []

    def observe(self):
        obs = super().observe()
        if self.hide[0] <= self.t_s < self.hide[1]:
            obs.robot = None
        return obs

    def command(self, target_cm, speed_cap_cm_s):
        self.commands.append((round(self.t_s, 2), target_cm))
        super().command(target_cm, speed_cap_cm_s)


def _run(tmp_path, world, hold_s=0.5):
    cfg = load_config(overrides={"protocol": {"acclimatisation_s": 30.0}, "robot": {"hold_when_lost_s": hold_s}})
    return TrialRun(cfg, plan=TrialPlan("competent", 1), world=world, track_path=tmp_path / "t.hdf5",
                    experimenter=ManualExperimenter())


def test_the_robot_holds_once_the_replica_is_lost_longer_than_configured_and_says_so(tmp_path):
    world = HidingWorld((0.98, 2.98))  # not seen in the steps at 1.00 .. 2.96 s
    run = _run(tmp_path, world, hold_s=0.48)  # 12 control steps of 0.04 s
    while run.t_s < 4.0:
        run.step()
    run.request_stop()
    run.step()
    run.finish()
    by_t = dict(world.commands)
    assert all(by_t[t] is None for t in by_t if 1.48 <= t < 3.0)  # held from 0.48 s after the loss on
    assert any(by_t[t] is not None for t in by_t if 3.1 <= t < 4.0)  # and moving again once it is back
    texts = [(round(e.t_s, 2), e.text) for e in run.events if e.type == "safety"]
    assert texts[0][0] == pytest.approx(1.48) and "lost for 0.5 s" in texts[0][1] and "holds still" in texts[0][1]
    assert texts[1][0] == pytest.approx(3.0) and "back after 2.0 s" in texts[1][1]


def test_an_emergency_stop_holds_the_robot_in_the_next_step_and_ends_the_trial_stopped(tmp_path):
    world = HidingWorld((99.0, 99.0))
    run = _run(tmp_path, world)
    while run.t_s < 2.0:
        run.step()
    assert world.commands[-1][1] is not None  # milling
    run.emergency_stop("emergency stop: the robot holds still")
    run.step()
    assert world.commands[-1][1] is None and run.done and run.status == "stopped"
    assert run.end_detail.startswith("emergency stop")
    run.finish()
