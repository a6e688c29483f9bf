"""The trial timeline of docs/method.md §2 and the control loop, on scripted and simulated worlds."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import h5py
import numpy as np
import pytest

from controller.config import TanksideConfig, load_config
from controller.experimenter import ManualExperimenter, SimulatedExperimenter
from controller.geometry import Tank
from controller.loop import TrialPlan, TrialRun, run_unpaced, simulated_trial
from controller.timeline import fish_has_left_box
from controller.trial_log import Phase, Stage
from controller.world import Pose
from tests.support.scripted_world import ScriptedWorld

SHORT = {"protocol": {"acclimatisation_s": 4.0, "trial_duration_s": 20.0, "lid_prompt_after_s": 6.0,
                      "box_prompt_after_s": 6.0, "max_emergence_s": 30.0, "experimenter_reaction_s": 1.0}}


def short_cfg(**extra) -> TanksideConfig:
    data = json.loads(json.dumps(SHORT))
    for k, v in extra.items():
        data.setdefault(k, {}).update(v)
    return load_config(overrides=data)


def test_fish_has_left_box_hand_worked():
    tank = Tank.from_config(TanksideConfig().tank)
    # Door at (-40.5, -40.5); moving along the normal (1,1)/sqrt2 by s cm gives box depth -s.
    r = 1 / math.sqrt(2)
    at = lambda s: Pose(-40.5 + s * r, -40.5 + s * r, 0.0)  # noqa: E731
    assert not fish_has_left_box(tank, at(1.4), 3.0)  # centre out, tail still inside
    assert fish_has_left_box(tank, at(1.5), 3.0)  # half a body length beyond the hypotenuse
    assert not fish_has_left_box(tank, Pose(-45, -45, 0), 3.0)


def leaves_at(t_leave: float):
    """A fish that sits in the box and swims out through the door at t_leave, then stays near (0, 0)."""
    def path(t, world):
        if t < t_leave:
            return (-45.0, -45.0)
        s = min(1.0, (t - t_leave) / 2.0)
        return (-45.0 + 45.0 * s, -45.0 + 45.0 * s)
    return path


def test_timeline_order_and_times(tmp_path):
    cfg = short_cfg()
    world = ScriptedWorld(leaves_at(8.0))
    run = TrialRun(cfg, plan=TrialPlan("competent", 1), world=world, track_path=tmp_path / "t.hdf5",
                   experimenter=SimulatedExperimenter(1.0))
    stages = []
    while not run.done:
        rec = run.step()
        if not stages or stages[-1][1] != rec.stage:
            stages.append((rec.t_s, rec.stage))
    summary = run.finish()
    names = [s for _, s in stages]
    assert names == [Stage.ACCLIMATISATION, Stage.EMERGENCE, Stage.TRIAL, Stage.ENDED]
    t_emergence = stages[1][0]
    assert t_emergence == pytest.approx(5.0, abs=0.05)  # door prompt at 4 s, acknowledged 1 s later
    assert world.log[0][1] == "door closed" and world.log[1] == (pytest.approx(5.0, abs=0.05), "door open")
    t_trial = stages[2][0]
    assert 8.0 < t_trial < 10.0
    assert stages[3][0] - t_trial == pytest.approx(20.0, abs=0.05)
    types = [e.type for e in run.events]
    assert types.index("prompt") < types.index("ack")
    assert [e.prompt_kind for e in run.events if e.type == "prompt"][0] == "door_opened"
    assert run.status == "completed"
    assert summary["left_start_box_s"] == pytest.approx(t_trial, abs=0.05)
    with h5py.File(tmp_path / "t.hdf5") as f:
        assert json.loads(f["tankside"].attrs["summary"])["mode"] == "competent"


def test_prompts_for_lid_and_box_and_no_emergence(tmp_path):
    cfg = short_cfg()
    world = ScriptedWorld(leaves_at(1e9))
    run = TrialRun(cfg, plan=TrialPlan("fixed", 2), world=world, track_path=tmp_path / "t.hdf5",
                   experimenter=SimulatedExperimenter(1.0))
    run_unpaced(run)
    prompts = [(e.t_s, e.prompt_kind) for e in run.events if e.type == "prompt"]
    assert [k for _, k in prompts] == ["door_opened", "lid_removed", "box_removed"]
    # door acknowledged at 5 s; lid prompt 6 s later; box prompt 6 s after the lid prompt.
    assert prompts[1][0] == pytest.approx(11.0, abs=0.05) and prompts[2][0] == pytest.approx(17.0, abs=0.05)
    assert [what for _, what in world.log] == ["door closed", "door open", "lid removed", "box removed"]
    assert run.status == "stopped"
    assert any("did not leave the start box" in e.text for e in run.events if e.type == "stage")


def test_manual_experimenter_waits_for_acknowledgement(tmp_path):
    cfg = short_cfg()
    world = ScriptedWorld(leaves_at(10.5))  # would leave at 10.5 s if the door were open
    exp = ManualExperimenter()
    run = TrialRun(cfg, plan=TrialPlan("competent", 3), world=world, track_path=tmp_path / "t.hdf5",
                   experimenter=exp)
    for _ in range(int(10 / cfg.dt_s)):
        rec = run.step()
    assert rec.stage == Stage.ACCLIMATISATION and run.pending_prompts == ["door_opened"]
    with pytest.raises(ValueError, match="unknown acknowledgement"):
        run.acknowledge("lid_off")
    run.acknowledge("door_opened")
    rec = run.step()
    assert rec.stage == Stage.EMERGENCE and run.pending_prompts == []
    run.request_stop("enough")
    while not run.done:
        run.step()
    assert run.status == "stopped"
    assert run.finish() is not None


def test_robot_holds_still_while_the_fish_is_lost(tmp_path):
    cfg = short_cfg()
    world = ScriptedWorld(lambda t, w: (10.0, 10.0))
    lost = {"on": False}
    observe = world.observe

    def observe_with_gap():
        obs = observe()
        if lost["on"]:
            obs.fish = [None]
        return obs

    world.observe = observe_with_gap
    run = TrialRun(cfg, plan=TrialPlan("competent", 4, use_start_box=False), world=world,
                   track_path=tmp_path / "t.hdf5")
    for _ in range(50):
        run.step()
    lost["on"] = True
    rec = run.step()
    assert rec.target_cm is None and rec.fish == [None]
    before = (world.robot.x_cm, world.robot.y_cm)
    for _ in range(10):
        run.step()
    assert (world.robot.x_cm, world.robot.y_cm) == before
    lost["on"] = False
    rec = run.step()
    assert rec.target_cm is not None


def test_abort_gives_no_summary(tmp_path):
    world = ScriptedWorld(leaves_at(0.0))
    run = TrialRun(short_cfg(), plan=TrialPlan("random", 5), world=world, track_path=tmp_path / "t.hdf5")
    for _ in range(10):
        run.step()
    run.abort()
    assert run_unpaced(run) is None and run.status == "aborted"


def test_unknown_mode_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown mode"):
        TrialRun(short_cfg(), plan=TrialPlan("bold", 1), world=ScriptedWorld(leaves_at(0)),
                 track_path=tmp_path / "t.hdf5")


def test_simulated_trial_same_seed_same_file(tmp_path):
    cfg = short_cfg()
    arrays = []
    for name in ("a", "b"):
        run = simulated_trial(cfg, "competent", 7, tmp_path / f"{name}.hdf5")
        run_unpaced(run)
        with h5py.File(tmp_path / f"{name}.hdf5") as f:
            arrays.append({k: f[k][()] for k in ("entities/fish_1/positions", "entities/robot_1/positions",
                                                  "tankside/carefulness", "tankside/phase")})
    for k in arrays[0]:
        np.testing.assert_array_equal(arrays[0][k], arrays[1][k])
    other = simulated_trial(cfg, "competent", 8, tmp_path / "c.hdf5")
    run_unpaced(other)
    with h5py.File(tmp_path / "c.hdf5") as f:
        assert not np.array_equal(f["entities/fish_1/positions"][:50], arrays[0]["entities/fish_1/positions"][:50])


def test_every_mode_runs_the_whole_timeline(tmp_path):
    cfg = short_cfg()
    for mode in ("competent", "fixed", "random", "inverse"):
        run = simulated_trial(cfg, mode, 11, tmp_path / f"{mode}.hdf5")
        summary = run_unpaced(run)
        assert summary["mode"] == mode
        with h5py.File(tmp_path / f"{mode}.hdf5") as f:
            phase = f["tankside/phase"][()]
            stage = f["tankside/stage"][()]
        assert set(np.unique(stage)) <= {0, 1, 2, 3} and stage[-1] == Stage.ENDED
        assert (phase[stage < Stage.TRIAL] == Phase.MILLING).all()
        assert Phase.APPROACH in phase[stage == Stage.TRIAL]


def run_cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "server.cli", *args], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("args, says", [
    (["simulate", "--mode", "bold"], "--mode must name a leader"),
    (["simulate", "--duration", "-5"], "--duration must be more than 0"),
    (["simulate", "--duration", "1e9"], "--duration must be more than 0"),
    (["simulate", "--fish", "0"], "--fish must be between"),
])
def test_simulate_bad_input(args, says, tmp_path):
    out = run_cli(*args, cwd=tmp_path)
    assert out.returncode == 2
    assert says in out.stderr and "Traceback" not in out.stderr


def test_simulate_json_matches_analyze(tmp_path):
    cfgfile = tmp_path / "short.toml"
    cfgfile.write_text("[protocol]\nacclimatisation_s = 4.0\nexperimenter_reaction_s = 1.0\n")
    out = run_cli("simulate", "--mode", "fixed", "--seed", "3", "--duration", "30", "--out",
                  str(tmp_path / "x.hdf5"), "--json", "--config", str(cfgfile))
    assert out.returncode == 0, out.stderr
    summary = json.loads(out.stdout)
    assert summary["mode"] == "fixed" and summary["duration_s"] == pytest.approx(30.0)
    again = run_cli("analyze", str(tmp_path / "x.hdf5"), "--json", "--config", str(cfgfile))
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)[0] | {"file": None} == summary | {"file": None}
