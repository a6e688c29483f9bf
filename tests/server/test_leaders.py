"""Plug-in leaders through a real `tankside serve` process (docs/leaders.md): GET /api/meta lists every leader
(the paper's, the installed example `wall` by its entry point, one named by --leader); a whole experiment of the
competent robot against `wall` alternates, its track files record the leader, its results, CSV and results
page compare the two; bad names are a 422 or a one-line exit 2."""

from __future__ import annotations

import csv
import io
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

import controller
from controller.tracks import read_track
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config

pytestmark = [pytest.mark.integration, pytest.mark.browser]  # real `tankside serve` processes; Chromium for the results page

ROOT = str(Path(controller.__file__).parent.parent)
PLUGIN = '''
from controller.leaders import Command

class Centre:
    name = "centre"
    version = "1.2"
    def reset(self, seed): pass
    def step(self, obs): return Command((0.0, 0.0), "lead")
'''


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("leaders")
    (d / "centre_plugin.py").write_text(PLUGIN)
    env = {"PYTHONPATH": os.pathsep.join([ROOT, str(d)])}
    with ServerProcess(d / "data", config=fast_config(d, trial_duration_s=20.0), speed=400.0, env=env,
                       extra_args=("--leader", "centre_plugin:Centre")) as srv:
        yield srv


def _run_trial(c, exp_id: int) -> dict:
    t = c.queue_trial(exp_id)
    c.start(t["id"])
    return c.wait(t["id"], timeout_s=90, poll_s=0.1)


def test_meta_lists_every_leader(server):
    meta = http.get(server.url + "/api/meta", timeout=10).json()
    by_name = {x["name"]: x for x in meta["leaders"]}
    assert list(by_name)[:4] == ["competent", "fixed", "random", "inverse"]
    assert all(by_name[m]["paper"] and by_name[m]["source"] == "paper" for m in meta["modes"])
    assert by_name["wall"]["source"].startswith("entry point wall = wall_leader:WallLeader")
    assert by_name["wall"]["version"] == "0.1.0" and not by_name["wall"]["paper"]
    assert by_name["centre"] == {"name": "centre", "source": "--leader centre_plugin:Centre", "version": "1.2",
                                 "paper": False}
    assert meta["experiment_control_modes"] == ["fixed", "random", "inverse", "wall", "centre"]
    # the API document offers them too
    schema = http.get(server.url + "/openapi.json", timeout=10).json()["components"]["schemas"]["ExperimentCreate"]
    assert "wall" in str(schema["oneOf"])


def test_unknown_control_mode_is_422_naming_it(server):
    r = http.post(server.url + "/api/experiments", json={"name": "bad", "control_mode": "bold"}, timeout=10)
    assert r.status_code == 422
    assert "'bold' names no leader" in r.text and "wall" in r.text
    r = http.post(server.url + "/api/experiments", json={"name": "bad2", "control_mode": "competent"}, timeout=10)
    assert r.status_code == 422


def test_whole_experiment_wall_against_competent(server, tmp_path):
    c = server.client()
    for i in range(4):
        f = c.register_fish(f"WL{i}")
        c.add_body_size(f["id"], 26.0 + i)
    exp = c.create_experiment("Walls", "wall", trial_duration_s=20)
    trials = [_run_trial(c, exp["id"]) for _ in range(4)]
    assert [t["mode"] for t in trials] == ["competent", "wall", "competent", "wall"]
    assert all(t["status"] == "completed" for t in trials), [t["status"] for t in trials]
    track = read_track(c.download_track(trials[1]["id"], tmp_path / "w.hdf5"))
    assert track.params["mode"] == "wall" and track.params["leader"] == "wall"
    assert track.params["leader_version"] == "0.1.0"

    res = http.get(server.url + f"/api/experiments/{exp['id']}/results", timeout=60).json()
    assert res["N"] == {"competent": 2, "wall": 2}
    cmp = res["comparison"]["follow_mean_s"]
    assert cmp["N1"] == 2 and cmp["N2"] == 2 and cmp["text"].startswith("competent: ") and ", wall: " in cmp["text"]
    rows = list(csv.DictReader(io.StringIO(
        http.get(server.url + f"/api/experiments/{exp['id']}/trials.csv", timeout=60).text)))
    mode_column = next(k for k in rows[0] if k.startswith("mode"))
    assert sorted(r[mode_column] for r in rows) == ["competent", "competent", "wall", "wall"]
    svg = http.get(server.url + f"/api/experiments/{exp['id']}/figures/follow.svg", timeout=60)
    assert svg.status_code == 200 and "wall" in svg.text

    # the results page shows the comparison (headless Chromium; skipped without it)
    from tests.support.panel_browser import chromium, expect

    with chromium() as b:
        pg = b.new_context(viewport={"width": 1366, "height": 900}).new_page()
        errors: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.set_default_timeout(15_000)
        pg.goto(server.url + "/#/experiments")
        select = pg.get_by_label("Control mode")  # the panel offers the plug-ins as control modes
        expect(select.locator("option")).to_have_text(["fixed (experiment 1)", "random (experiment 2)",
                                                       "inverse (experiment 3)", "wall (plug-in leader 0.1.0)",
                                                       "centre (plug-in leader 1.2)"])
        pg.get_by_role("link", name="Results of Walls").click()
        table = pg.get_by_role("table", name=re.compile("Mann-Whitney U"))
        row = table.get_by_role("row", name=re.compile("Mean follow episode"))
        expect(row).to_contain_text("N1/N2=2/2")
        expect(row.locator("code")).to_contain_text(re.compile(r"^competent: .*, wall: .*U=.*P=.*CLES="))
        trials_table = pg.get_by_role("table", name=re.compile("Analysed trials"))
        expect(trials_table.locator("tbody tr")).to_have_count(4)
        expect(trials_table).to_contain_text("wall")
        assert not errors, errors


def test_a_plugin_named_by_leader_runs_a_trial(server):
    c = server.client()
    f = c.register_fish("CE0")
    exp = c.create_experiment("Centre", "centre", trial_duration_s=20, first_mode="centre")
    t = _run_trial(c, exp["id"])
    assert t["mode"] == "centre" and t["status"] == "completed" and t["fish_id"] == f["id"]


def test_serve_with_a_bad_leader_exits_2_in_one_line(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith("TANKSIDE_")} | {"PYTHONPATH": ROOT}
    r = subprocess.run([sys.executable, "-m", "server.cli", "serve", "--data", str(tmp_path / "d"), "--no-viewer",
                        "--leader", "nowhere_module:Leader"], capture_output=True, text=True, env=env, timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "'nowhere_module:Leader' does not import" in lines[0]
