"""The per-trial summary (docs/method.md §8) on hand-built tracks with known answers, and on the real robot trial."""

from __future__ import annotations

import math
from pathlib import Path

import h5py
import numpy as np
import pytest

import types
import typing

from controller.analysis.summary import TrialSummary, summarise
from controller.config import TanksideConfig, load_config
from controller.trial_log import Event, Phase, Stage, StepRow
from controller.tracks import TrackWriter, read_track
from controller.world import Pose
from tests.support.reference_data import real_data, robot_trial_reference, write_stand_in_robot_trial
DT = 0.04

# The scripted trial (steps at 25 Hz):
#   0..99      emergence, milling                    -> left the box at 100 * 0.04 = 4.0 s
#   100..149   approach A1 (50 steps)
#   150..499   lead, O = 0.6                         -> raw following 150..499 (350 steps)
#   500..749   approach A2 (250 steps)               -> a gap of 250 >= 200: not bridged
#   750..999   lead, O = 0.3 for 750..799, then 0.6  -> raw 800..999 (200 steps)
#   1000..1049 approach A3 (50 steps)                -> a gap of 50 < 200: bridged
#   1050..1099 lead, O = 0.6                         -> raw 1050..1099, touches the trial's end
#   1100..1104 ended, stopped
# Episodes: [150, 500) = [6.0, 20.0] s and [800, 1100) = [32.0, 44.0] s: 350 + 300 steps = 26 s, mean 13 s.
PLAN = [(0, 100, Stage.EMERGENCE, Phase.MILLING, 0.0),
        (100, 150, Stage.TRIAL, Phase.APPROACH, 0.0),
        (150, 500, Stage.TRIAL, Phase.LEAD, 0.6),
        (500, 750, Stage.TRIAL, Phase.APPROACH, 0.0),
        (750, 800, Stage.TRIAL, Phase.LEAD, 0.3),
        (800, 1000, Stage.TRIAL, Phase.LEAD, 0.6),
        (1000, 1050, Stage.TRIAL, Phase.APPROACH, 0.0),
        (1050, 1100, Stage.TRIAL, Phase.LEAD, 0.6),
        (1100, 1105, Stage.ENDED, Phase.STOPPED, 0.0)]


def _scripted_track(path: Path) -> Path:
    w = TrackWriter(path, fish_names=["fish_1"], robot_name="robot_1", dt_s=DT, attrs={"mode": "competent"})
    fx = rx = 0.0
    for a, b, stage, phase, o in PLAN:
        for i in range(a, b):
            approach = phase == Phase.APPROACH
            fx += (5.0 if approach else 10.0) * DT  # fish 5 cm/s in approach, 10 cm/s otherwise
            rx += (8.0 if approach else 0.0) * DT  # robot 8 cm/s in approach, still otherwise
            in_trial = stage == Stage.TRIAL
            w.append(StepRow(
                step=i, t_s=i * DT, stage=stage, phase=phase,
                fish=[None if i == 120 else Pose(fx, 0.0, 0.0)],  # one lost sample inside A1
                robot=Pose(rx, 30.0, 0.0), target_cm=None,
                carefulness=(0.3 if i < 600 else 0.7) if in_trial else 0.9,
                avoidance_score=0.2 if in_trial else 0.9,
                follow_score=o, trial_time_s=(i - 100) * DT if i >= 100 else None))
    w.add_event(Event(1104 * DT, "stage", "ended (completed): trial duration 40 s reached", stage="ended",
                      end_reason="completed"))
    w.close()
    return path


def test_scripted_trial_has_the_hand_worked_summary(tmp_path):
    s = summarise(read_track(_scripted_track(tmp_path / "t.hdf5")), TanksideConfig())
    assert s["mode"] == "competent" and s["status"] == "completed" and s["notes"] == []
    assert s["left_start_box_s"] == 4.0
    assert s["duration_s"] == 40.0 and s["file_duration_s"] == pytest.approx(44.2)
    assert s["follow_episodes"] == [[6.0, 20.0], [32.0, 44.0]]
    assert s["follow_count"] == 2 and s["follow_total_s"] == 26.0 and s["follow_mean_s"] == 13.0
    assert s["approach_count"] == 3
    assert s["approach_duration_mean_s"] == pytest.approx(350 * DT / 3)  # (50 + 250 + 50) steps / 3
    # following after each approach, up to the next one: [100,500) 350 steps, [500,1000) 200, [1000,1100) 100
    assert s["follow_by_approach_s"] == [14.0, 8.0, 4.0]
    # X = 30 s = 750 steps is never reached (650 steps of following in all)
    assert s["approaches_before_follow"] is None
    assert s["avoidance_mean"] == pytest.approx(0.2)  # trial proper only (0.9 before)
    assert s["carefulness_mean"] == pytest.approx(0.5)  # 500 steps at 0.3, 500 at 0.7
    assert s["fish_speed_approach_mean"] == pytest.approx(5.0)  # the lost sample's NaN steps left out
    assert s["robot_speed_approach_mean"] == pytest.approx(8.0)


def test_the_summary_has_exactly_the_keys_and_kinds_its_type_declares(tmp_path):
    s = summarise(read_track(_scripted_track(tmp_path / "t.hdf5")), TanksideConfig())
    hints = typing.get_type_hints(TrialSummary)
    assert list(s) == list(hints)  # the same keys, in the declared order
    for key, value in s.items():
        hint = hints[key]
        alternatives = typing.get_args(hint) if isinstance(hint, types.UnionType) else (hint,)
        kinds = tuple(typing.get_origin(a) or a for a in alternatives)  # list[float] -> list
        assert isinstance(value, kinds), f"{key}: {value!r} is not a {hint}"


@pytest.mark.parametrize("x_s, expected", [
    (10.0, 1),  # 250 steps: reached at step 150 + 250 = 400; approaches started before: A1 (100)
    (20.0, 2),  # 500 steps: 350 in the first episode, 150 more -> step 950; A1 (100) and A2 (500)
    (26.0, 3),  # 650 steps: reached at the very end (1100): A1, A2 and A3 (1000)
    (0.0, 1),  # at the first episode's start (150): A1
])
def test_approaches_before_x_seconds_of_following(tmp_path, x_s, expected):
    cfg = load_config(overrides={"analysis": {"follow_before_approaches_s": x_s}})
    s = summarise(read_track(_scripted_track(tmp_path / "t.hdf5")), cfg)
    assert s["approaches_before_follow"] == expected


def test_episode_rules_come_from_the_config(tmp_path):
    # the gap 500..799 is 300 steps (A2, then lead with O = 0.3): bridged with 301, not with 300
    path = _scripted_track(tmp_path / "t.hdf5")
    cfg = load_config(overrides={"analysis": {"bridge_gap_steps": 301}})
    assert summarise(read_track(path), cfg)["follow_episodes"] == [[6.0, 44.0]]
    cfg = load_config(overrides={"analysis": {"bridge_gap_steps": 300}})
    assert summarise(read_track(path), cfg)["follow_episodes"] == [[6.0, 20.0], [32.0, 44.0]]
    cfg = load_config(overrides={"analysis": {"follow_threshold": 0.7}})
    assert summarise(read_track(tmp_path / "t.hdf5"), cfg)["follow_count"] == 0


def test_trial_that_never_started(tmp_path):
    w = TrackWriter(tmp_path / "t.hdf5", fish_names=["fish_1"], robot_name="robot_1", dt_s=DT,
                    attrs={"mode": "fixed"})
    for i in range(50):
        w.append(StepRow(i, i * DT, Stage.EMERGENCE, Phase.MILLING, [Pose(0, 0, 0)], Pose(1, 1, 0),
                            None, 0.5, 0.5, 0.5))
    w.close()
    s = summarise(read_track(tmp_path / "t.hdf5"), TanksideConfig())
    assert s["left_start_box_s"] is None and s["duration_s"] == 0.0 and s["follow_episodes"] == []
    assert s["approach_count"] == 0 and s["avoidance_mean"] is None and s["follow_mean_s"] == 0.0
    assert any("never started" in n for n in s["notes"])


def test_foreign_file_every_frame_lead(tmp_path):
    """A robofish file of another tool at 20 Hz: fish 20 cm behind the robot, both moving +x at 10 cm/s.

    d_t = (0.5 cm . rho/|rho|) / 0.05 s = 10 cm/s -> o = 1, e = 0, always in the zone: O rises from 0.5,
    so the whole file is one episode [0, 10 s] (touching both ends). E_0 = 0.5 (the first step has no d),
    then E_t = 0.5 * (1 - 0.0025)^t, so mean E = (0.5 + sum_{t=1}^{199} 0.5 * 0.9975^t) / 200.
    """
    n = 200  # steps of 0.05 s
    p = tmp_path / "foreign.hdf5"
    x = -50 + 0.5 * np.arange(n)
    with h5py.File(p, "w") as f:
        f.attrs["format_version"] = np.array([1, 0], np.int32)
        f.create_group("samplings").attrs["default"] = "20 hz"
        f["samplings"].create_group("20 hz").attrs["frequency_hz"] = np.float32(20)
        for name, cat, dx in (("f", "fish", 0.0), ("r", "robot", 20.0)):
            g = f.create_group(f"entities/{name}")
            g.attrs["category"] = cat
            g["positions"] = np.stack([x + dx, np.zeros(n)], axis=1).astype(np.float32)
            g["orientations"] = np.tile([1.0, 0.0], (n, 1)).astype(np.float32)
    s = summarise(read_track(p), TanksideConfig())
    assert "no phase information: every frame taken as lead" in s["notes"]
    assert s["mode"] is None and s["left_start_box_s"] is None and s["carefulness_mean"] is None
    assert s["follow_episodes"] == [[0.0, 10.0]] and s["follow_mean_s"] == 10.0
    expected_e = (0.5 + sum(0.5 * 0.9975 ** t for t in range(1, n))) / n
    assert s["avoidance_mean"] == pytest.approx(expected_e, rel=1e-5)
    assert s["approach_count"] is None and s["fish_speed_approach_mean"] is None
    assert s["fish_speed_mean"] == pytest.approx(10.0, rel=1e-4)
    assert math.isclose(s["duration_s"], 10.0)


def test_real_robot_trial_analyses(tmp_path):
    """The RoboFish lab's robot trial (20 Hz, no phase record) when it is next to the checkout, otherwise a
    stand-in in its layout whose fish follows the robot from 60 s to 300 s (tests/support/reference_data.py)."""
    ref = robot_trial_reference()
    files = real_data("robot-trials")
    p = files[0] if files else write_stand_in_robot_trial(tmp_path / ref["file"]["name"], ref)
    s = summarise(read_track(p), TanksideConfig())
    assert "no phase information: every frame taken as lead" in s["notes"]
    assert s["frequency_hz"] == 20.0 and s["duration_s"] == pytest.approx(13376 / 20)
    assert s["carefulness_mean"] is None and 0.0 <= s["avoidance_mean"] <= 1.0
    assert s["follow_count"] == len(s["follow_episodes"]) > 0
    for a, b in s["follow_episodes"]:
        assert 0.0 <= a < b <= s["duration_s"]
    assert s["follow_total_s"] == pytest.approx(sum(b - a for a, b in s["follow_episodes"]))
    if files:  # the figures kept in the repository are the real trial's
        assert s["follow_count"] == ref["summary"]["follow_count"]
        assert s["follow_total_s"] == pytest.approx(ref["summary"]["follow_total_s"], rel=1e-4)
        assert s["avoidance_mean"] == pytest.approx(ref["summary"]["avoidance_mean"], rel=1e-4)
    else:  # the stand-in's following is found, from about when it starts to when it ends
        assert any(a <= 62.0 and b >= 300.0 for a, b in s["follow_episodes"]), s["follow_episodes"]
