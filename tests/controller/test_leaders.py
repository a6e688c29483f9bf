"""Leaders (controller/leaders.py, docs/leaders.md): the paper's modes behind the interface, plug-ins from the
entry point and from --leader, the safety checks (bounds, speed caps, exceptions, the step budget), the
track file's record of the leader, and the command line's errors."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from controller import leaders
from controller.config import load_config
from controller.insilico import TrialSpec, run_trial
from controller.leaders import Command, check_command
from controller.loop import TrialPlan, TrialRun, run_unpaced, simulated_trial
from controller.trial_log import Phase, Stage
from controller.tracks import read_track
from tests.support.scripted_world import ScriptedWorld

SHORT = {"protocol": {"acclimatisation_s": 4.0, "trial_duration_s": 20.0, "lid_prompt_after_s": 6.0,
                      "box_prompt_after_s": 6.0, "max_emergence_s": 30.0, "experimenter_reaction_s": 1.0}}

PLUGINS = '''
import time
from controller.leaders import Command

class Raising:
    name = "raising"
    def reset(self, seed): self.n = 0
    def step(self, obs):
        self.n += 1
        if self.n > 50:
            raise RuntimeError("model file missing")
        return Command((0.0, 0.0), "lead")

class Outside:
    name = "outside"
    version = "2.5"
    def reset(self, seed): self.n = 0
    def step(self, obs):
        self.n += 1
        return Command((0.0, 0.0) if self.n < 30 else (80.0, 0.0), "lead")

class Busy:
    name = "busy"
    def reset(self, seed): self.n = 0
    def step(self, obs):
        self.n += 1
        if self.n > 40:
            t0 = time.thread_time()
            while time.thread_time() - t0 < 0.015:
                pass
        return Command((0.0, 0.0), "lead")

class Sleepy:
    name = "sleepy"
    def reset(self, seed): self.n = 0
    def step(self, obs):
        self.n += 1
        if self.n > 40:
            time.sleep(0.02)
        return Command((0.0, 0.0), "lead")

class Racer:
    name = "racer"
    def reset(self, seed): pass
    def step(self, obs):
        x = 30.0 if obs.robot_xy_cm is None or obs.robot_xy_cm[0] < 0 else -30.0
        return Command((x, 0.0), "sprint", speed_cap_cm_s=500.0)

class Fixed2:
    name = "fixed"
    def reset(self, seed): pass
    def step(self, obs): return Command(None, "idle")

class Racer2(Racer):
    pass
'''


@pytest.fixture()
def plugins(tmp_path, monkeypatch):
    (tmp_path / "test_plugin_leaders.py").write_text(PLUGINS)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delenv(leaders.ENV_VAR, raising=False)
    return tmp_path


def use(monkeypatch, *classes: str) -> None:
    monkeypatch.setenv(leaders.ENV_VAR, ",".join(f"test_plugin_leaders:{c}" for c in classes))


def fish_near_centre(t, world):
    return (8.0 * math.cos(0.2 * t), 8.0 * math.sin(0.2 * t))


def scripted_run(cfg, mode, tmp_path, name="t.hdf5"):
    world = ScriptedWorld(fish_near_centre, robot_start=(-20.0, -20.0))
    run = TrialRun(cfg, plan=TrialPlan(mode, 3, use_start_box=False), world=world, track_path=tmp_path / name)
    return run, world


def test_the_paper_modes_are_leaders_and_the_entry_point_adds_wall():
    specs = leaders.available_leaders()
    for m in ("competent", "fixed", "random", "inverse"):
        assert specs[m].is_paper and specs[m].source == "paper"
    wall = specs["wall"]  # examples/wall_leader, installed by scripts/setup
    assert not wall.is_paper and "entry point wall = wall_leader:WallLeader" in wall.source
    assert wall.version == "0.1.0"


def test_a_paper_mode_runs_as_a_leader_and_its_file_names_it(tmp_path):
    cfg = load_config(overrides=SHORT)
    run, _ = scripted_run(cfg, "competent", tmp_path)
    assert isinstance(run.leader, leaders.PaperLeader) and isinstance(run.leader, leaders.Leader)
    summary = run_unpaced(run)
    track = read_track(tmp_path / "t.hdf5")
    assert track.params["leader"] == "competent" and track.params["leader_source"] == "paper"
    assert summary["status"] == "completed" and summary["mode"] == "competent"


@pytest.mark.parametrize("mode", ["competent", "fixed", "random", "inverse"])
def test_the_paper_modes_direct_path_records_what_the_checked_path_does(mode):
    """The paper's modes skip the interface's LeaderObservation, StepGuard and check_command (TrialRun._paper_step):
    they keep its bounds by construction, so the checked path (guard_paper_mode) records the same steps and
    events, to the bit (repr of every row: floats round-trip, NaN included)."""
    cfg = load_config(overrides={**SHORT, "protocol": {**SHORT["protocol"], "trial_duration_s": 120.0}})
    out = {}
    for checked in (False, True):
        run = simulated_trial(cfg, mode, 3, None, in_memory=True, guard_paper_mode=checked)
        assert run.leader_checked is checked
        rows = []
        while not run.done:
            rows.append(repr(run.step()))
        out[checked] = rows, [repr(e) for e in run.events], run.finish()
    direct, checked = out[False], out[True]
    assert len(direct[0]) > 3000 and any("approach -> lead" in e for e in direct[1])  # both phases ran
    assert direct == checked


def test_a_plugin_is_always_checked(plugins, monkeypatch):
    use(monkeypatch, "Racer")
    run = simulated_trial(load_config(overrides=SHORT), "racer", 1, None, in_memory=True, guard_paper_mode=False)
    assert run.leader_checked


def test_check_command_bounds_and_caps():
    ok = check_command(Command((49.0, -10.0), "lead", 100.0), 50, 50, 5, 21.8, 30.0)
    assert ok == ((45.0, -10.0), 30.0, None)  # clamped inside the margin like the paper's; cap at 30 cm/s
    assert check_command(Command(None, "idle"), 50, 50, 5, 21.8, 30.0) == (None, 21.8, None)
    for bad in (Command((50.5, 0.0)), Command((0.0, -51.0)), Command((math.nan, 0.0)), Command(("a", 0))):
        target, cap, problem = check_command(bad, 50, 50, 5, 21.8, 30.0)
        assert target is None and cap == 0.0 and problem
    assert "outside the tank" in check_command(Command((60.0, 0.0)), 50, 50, 5, 21.8, 30.0)[2]
    assert "not a Command" in check_command((1.0, 2.0), 50, 50, 5, 21.8, 30.0)[2]
    assert check_command(Command((0.0, 0.0), speed_cap_cm_s=-1.0), 50, 50, 5, 21.8, 30.0)[2]


@pytest.mark.parametrize("name, reason", [
    ("Raising", "the leader raised RuntimeError: model file missing"),
    ("Outside", "target (80.0, 0.0) cm lies outside the tank"),
    ("Busy", "the leader's step took"),
    ("Sleepy", "the leader's step waited"),
])
def test_a_faulty_leader_stops_the_trial_the_robot_holds_nothing_is_lost(plugins, monkeypatch, tmp_path, name, reason):
    use(monkeypatch, name)
    cfg = load_config(overrides=SHORT)
    run, world = scripted_run(cfg, name.lower(), tmp_path)
    recs = []
    while not run.done:
        recs.append(run.step())
    summary = run.finish()
    assert run.status == "stopped" and reason in run.end_detail
    stop_events = [e for e in run.events if e.type == "leader"]
    assert len(stop_events) == 1 and reason in stop_events[0].text
    i = next(k for k, r in enumerate(recs) if r.t_s >= stop_events[0].t_s)
    assert all(r.target_cm is None for r in recs[i:])  # the robot holds from the faulty step on
    assert world.target is None and world.cap == 0.0
    # every step up to the end is in the file, and the summary is the file's
    track = read_track(tmp_path / "t.hdf5")
    assert track.n_steps == len(recs)
    assert summary["status"] == "stopped" and summary["mode"] == name.lower()
    assert any(reason in e.text for e in track.events)


def test_a_leaders_speed_is_capped_at_the_papers_highest_cap(plugins, monkeypatch, tmp_path):
    use(monkeypatch, "Racer")
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 30.0}})
    run = simulated_trial(cfg, "racer", 2, tmp_path / "r.hdf5")
    summary = run_unpaced(run)
    assert summary["status"] == "completed"
    track = read_track(tmp_path / "r.hdf5")
    pos = track.robot.positions[track.tankside["stage"] == Stage.TRIAL]
    speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / track.dt_s
    assert 25.0 < np.nanmax(speed) <= leaders.max_speed_cap_cm_s(cfg) * 1.05  # 500 cm/s asked, ~30 cm/s driven
    phases = track.tankside["phase"][track.tankside["stage"] == Stage.TRIAL]
    assert set(np.unique(phases)) <= {Phase.OTHER, Phase.STOPPED}  # "sprint" is a label of its own
    assert any("-> sprint: leader racer" in e.text for e in track.events)


def test_the_wall_leader_runs_in_silico_and_its_file_records_name_and_version(tmp_path):
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 120.0}})
    path = tmp_path / "w.hdf5"
    summary = run_trial(cfg, TrialSpec(1, "wall", 4, str(path)))
    assert summary["mode"] == "wall" and summary["status"] == "completed"
    track = read_track(path)
    assert track.params["leader"] == "wall" and track.params["leader_version"] == "0.1.0"
    phases = set(np.unique(track.tankside["phase"][track.tankside["stage"] == Stage.TRIAL]))
    assert Phase.LEAD in phases  # it drove along the walls with the fish near
    # the in-memory path (no file: a plug-in never runs compiled) gives the same summary
    again = run_trial(cfg, TrialSpec(1, "wall", 4, None))
    assert {k: again[k] for k in ("follow_total_s", "approach_count")} == \
        {k: summary[k] for k in ("follow_total_s", "approach_count")}
    with pytest.raises(ValueError, match="compiled engine runs the paper's modes only"):
        run_trial(cfg, TrialSpec(1, "wall", 4, None), engine="compiled")


def test_two_leaders_with_one_name_are_refused_naming_both(plugins, monkeypatch):
    use(monkeypatch, "Fixed2")
    with pytest.raises(leaders.LeaderError, match="two leaders are named 'fixed': paper and --leader "
                                                  "test_plugin_leaders:Fixed2"):
        leaders.available_leaders()
    use(monkeypatch, "Racer", "Racer2")
    with pytest.raises(leaders.LeaderError, match="--leader test_plugin_leaders:Racer and --leader "
                                                  "test_plugin_leaders:Racer2"):
        leaders.available_leaders()


def tankside(*args, cwd, pythonpath):
    import os

    env = {k: v for k, v in os.environ.items() if k != leaders.ENV_VAR}
    env["PYTHONPATH"] = os.pathsep.join(pythonpath)
    return subprocess.run([sys.executable, "-m", "server.cli", *args], capture_output=True, text=True, cwd=cwd,
                          env=env)


def test_cli_leader_path_runs_and_bad_names_exit_2(plugins, tmp_path):
    import controller

    root = str(__import__("pathlib").Path(controller.__file__).parent.parent)
    pp = [root, str(plugins)]
    r = tankside("simulate", "--leader", "test_plugin_leaders:Racer", "--mode", "racer", "--duration", "10",
                 "--seed", "1", "--out", str(tmp_path / "s.hdf5"), "--json", cwd=tmp_path, pythonpath=pp)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["mode"] == "racer"
    r = tankside("insilico", "--leader", "test_plugin_leaders:Racer", "--trials", "2", "--duration", "10",
                 "--workers", "1", "--json", cwd=tmp_path, pythonpath=pp)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["control"] == "racer" and [t["mode"] for t in out["trials"]] == ["competent", "racer"]
    for args, words in [
        (("simulate", "--mode", "bold"), "--mode must name a leader"),
        (("insilico", "--control", "bold"), "--control must be one of fixed, random, inverse"),
        (("insilico", "--leader", "no_such_module:Leader"), "'no_such_module:Leader' does not import"),
        (("power", "--leader", "test_plugin_leaders"), "is not of the form package.module:Class"),
        (("simulate", "--leader", "test_plugin_leaders:Fixed2"), "two leaders are named 'fixed'"),
    ]:
        r = tankside(*args, cwd=tmp_path, pythonpath=pp)
        assert r.returncode == 2, (args, r.stderr)
        lines = r.stderr.strip().splitlines()
        assert len(lines) == 1 and words in lines[0], (args, r.stderr)


def test_the_paper_leader_wrapper_keeps_the_papers_numbers():
    """The per-step path of a paper mode (its behaviour called directly) gives the compiled engine's numbers."""
    cfg = load_config(overrides={"protocol": {"trial_duration_s": 60.0}})
    python = run_trial(cfg, TrialSpec(0, "random", 5, None), engine="python")
    compiled = run_trial(cfg, TrialSpec(0, "random", 5, None), engine="compiled")
    assert python == compiled


def test_study_and_power_take_a_plugin_as_the_control(capsys):
    from server.cli import main

    assert main(["study", "--experiment", "1", "--control", "wall", "--fish", "2", "--pretrials", "2",
                 "--duration", "10", "--workers", "1", "--json"]) == 0
    study = json.loads(capsys.readouterr().out)
    assert study["control"] == "wall" and study["results"]["N"] == {"competent": 1, "wall": 1}
    assert main(["power", "--control", "wall", "--n", "2,4", "--pool", "2", "--replicates", "5",
                 "--duration", "10", "--workers", "1", "--json"]) == 0
    power = json.loads(capsys.readouterr().out)
    assert power["control"] == "wall" and power["n"] == [2, 4]


def test_a_broken_installed_leader_does_not_stop_the_others(tmp_path, monkeypatch):
    """An installed distribution whose entry point does not import: skipped in the list, named when asked for."""
    info = tmp_path / "broken_leader-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-leader\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[tankside.leaders]\nbroken = no_such_module_xyz:Leader\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    specs = leaders.available_leaders()
    assert "competent" in specs and "wall" in specs and "broken" not in specs
    with pytest.raises(leaders.LeaderError, match="entry point broken = no_such_module_xyz:Leader of broken-leader "
                                                  "'no_such_module_xyz:Leader' does not import"):
        leaders.find_leader("broken")


def test_the_installed_leaders_are_scanned_again_only_when_the_import_path_changes(tmp_path, monkeypatch):
    """The entry points are read once (about 5 ms a scan, asked for by every page's vocabulary) and again when a
    folder of the import path changes: a leader installed while the service runs is known at the next ask."""
    monkeypatch.syspath_prepend(str(tmp_path))
    first = leaders._installed_leaders()
    assert leaders._installed_leaders() is first  # nothing changed: not scanned again
    assert "late" not in leaders.available_leaders()
    (tmp_path / "late_leader.py").write_text("class Late:\n    name = 'late'\n")
    info = tmp_path / "late_leader-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: late-leader\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[tankside.leaders]\nlate = late_leader:Late\n")
    assert leaders._installed_leaders() is not first
    assert leaders.available_leaders()["late"].source == "entry point late = late_leader:Late of late-leader"
