"""In-silico experiments: alternation, one fish per trial, independence of the worker count."""

import json
import subprocess
import sys

from controller.config import load_config
from controller.insilico import plan_trials, run_experiment


def test_plan_alternates_and_tests_each_fish_once():
    specs = plan_trials("random", 6, 100, None)
    assert [s.mode for s in specs] == ["competent", "random"] * 3
    assert len({s.seed for s in specs}) == 6 and specs[0].seed == 100


def test_same_result_with_one_or_two_workers(tmp_path):
    cfg = load_config(overrides={"protocol": {"acclimatisation_s": 2.0, "trial_duration_s": 15.0}})
    one = run_experiment(cfg, "inverse", 4, seed=5, workers=1)
    two = run_experiment(cfg, "inverse", 4, seed=5, workers=2, out_dir=tmp_path)
    strip = lambda r: [{k: v for k, v in s.items() if k != "file"} for s in r["trials"]]  # noqa: E731
    assert strip(one) == strip(two)
    assert [s["mode"] for s in one["trials"]] == ["competent", "inverse"] * 2
    assert one["comparison"]["carefulness_mean"]["N1"] == 2
    assert len(list(tmp_path.glob("*.hdf5"))) == 4


def test_cli_json_and_bad_input(tmp_path):
    cfgfile = tmp_path / "c.toml"
    cfgfile.write_text("[protocol]\nacclimatisation_s = 2.0\n")
    out = subprocess.run([sys.executable, "-m", "server.cli", "insilico", "--trials", "2", "--duration", "10",
                          "--workers", "1", "--json", "--config", str(cfgfile)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert [t["mode"] for t in result["trials"]] == ["competent", "fixed"]
    bad = subprocess.run([sys.executable, "-m", "server.cli", "insilico", "--trials", "1"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "--trials must be between" in bad.stderr
