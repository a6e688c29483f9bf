"""Power analysis (controller/power.py): Wilson intervals by hand, power from pools with and without a
difference, the paper's direction, n_for_80, and `tankside power` end to end with its bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from controller.power import detected, power_curve, split_fish, wilson_interval
from server.cli import main
from tests.support.server_process import fast_config


def test_wilson_interval_by_hand():
    # 8 of 10, z = 1.96: centre = (0.8 + 1.96^2/20) / (1 + 1.96^2/10) = 0.99207 / 1.38415 = 0.71674
    # half = 1.96 sqrt(0.8*0.2/10 + 1.96^2/400) / 1.38415 = 1.96 * 0.160012 / 1.38415 = 0.22658
    lo, hi = wilson_interval(8, 10)
    assert lo == pytest.approx(0.4902, abs=1e-4) and hi == pytest.approx(0.9433, abs=1e-4)
    assert wilson_interval(0, 20)[0] == 0.0 and wilson_interval(20, 20)[1] == 1.0


def test_split_follows_the_alternation():
    assert split_fish(46) == (23, 23) and split_fish(5) == (3, 2)


def _pool(values, key):
    return [{key: float(v)} for v in values]


def test_power_grows_with_n_and_needs_the_papers_direction():
    rng = np.random.default_rng(1)
    # competent follows longer, approaches less, avoids less: the paper's experiment 1 directions
    comp = [{"follow_mean_s": f, "approach_count": a, "avoidance_mean": e}
            for f, a, e in zip(rng.normal(50, 20, 200), rng.normal(10, 5, 200), rng.normal(0.45, 0.1, 200))]
    ctrl = [{"follow_mean_s": f, "approach_count": a, "avoidance_mean": e}
            for f, a, e in zip(rng.normal(30, 20, 200), rng.normal(20, 5, 200), rng.normal(0.45, 0.1, 200))]
    r = power_curve(comp, ctrl, "fixed", [6, 20, 60], replicates=300, seed=3)
    follow = r["power"]["follow_mean_s"]
    assert follow[0] < follow[1] < follow[2] and follow[2] > 0.9
    assert r["power"]["approach_count"][2] == 1.0
    assert max(r["power"]["avoidance_mean"]) < 0.15  # no difference: about alpha / 2 in one direction
    assert r["n_for_80"]["approach_count"] in (6, 20) and r["n_for_80"]["avoidance_mean"] is None
    for m, cis in r["ci95"].items():
        for p, (lo, hi) in zip(r["power"][m], cis):
            assert lo <= p <= hi
    # the random control's avoidance direction is the other way round (docs/method.md §9)
    swapped = power_curve(ctrl, comp, "random", [60], replicates=100, seed=3)
    assert swapped["power"]["follow_mean_s"] == [0.0]  # significant, but the wrong way


def test_detected_is_per_replicate():
    x1 = np.array([[5.0, 6, 7, 8, 9, 10], [1, 2, 3, 4, 5, 6]])
    x2 = np.array([[1.0, 2, 3, 1, 2, 3], [1, 2, 3, 4, 5, 6]])
    assert detected(x1, x2, +1, 0.05).tolist() == [True, False]
    assert detected(x1, x2, -1, 0.05).tolist() == [False, False]


def test_power_command_json(tmp_path):
    cfg = fast_config(tmp_path)
    out = subprocess.run([sys.executable, "-m", "server.cli", "power", "--control", "fixed", "--n", "4,6",
                          "--replicates", "40", "--pool", "3", "--duration", "15", "--workers", "1", "--json",
                          "--plot", str(tmp_path / "power.png"), "--config", str(cfg)],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    assert r["control"] == "fixed" and r["n"] == [4, 6]
    assert set(r["power"]) == set(r["n_for_80"]) == {"follow_mean_s", "approach_count", "avoidance_mean"}
    assert all(len(v) == 2 and all(0 <= p <= 1 for p in v) for v in r["power"].values())
    assert r["pool"] == {"competent": 3, "fixed": 3}
    assert (tmp_path / "power.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("argv, words", [
    (["power", "--n", "0"], "at least 2 fish"),
    (["power", "--n", "10,-4"], "at least 2 fish"),
    (["power", "--replicates", "-5"], "--replicates must be"),
    (["power", "--control", "clever"], "--control must be one of"),
    (["power", "--pool", "1"], "--pool must be"),
    (["power", "--plot", "/nonexistent-folder/p.png"], "--plot: the folder"),
    (["study", "--experiment", "4"], "--experiment must be"),
    (["study", "--fish", "0"], "--fish must be"),
    (["study", "--pretrials", "-2"], "--pretrials must be"),
    (["insilico", "--control", "clever"], "--control must be one of"),
    (["study", "--scheduler", "localhost:8786"], "an address like tcp://HOST:8786"),
    (["study", "--workers", "0"], "--workers must be at least 1"),
])
def test_bad_input_is_one_line_exit_2(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and words in err[0], err
