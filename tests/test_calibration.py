"""Calibration of the simulated guppy against real pairs (issue 2): two simulated guppies without the
robot, compared with ../shared/data/live-pairs by `tankside evaluate` at 25 Hz.

Targets: Wasserstein distance of speed <= 1.5 cm/s, of distance to the wall <= 1.2 cm, of heading change
per step <= 0.6 degrees (two halves of the real data differ by about 1.1, 0.8 and 0.3; gym-guppy's best
fish reaches 3.1, 1.8 and 2.3).
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

LIVE_PAIRS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "live-pairs"
SEEDS = range(8)  # pool at least 8 simulated pairs: the real pairs differ a lot from one another


def cli(*args):
    return subprocess.run([sys.executable, "-m", "server.cli", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def evaluation(tmp_path_factory):
    real = sorted(LIVE_PAIRS.glob("*.hdf5"))
    if not real:
        pytest.skip(f"real data not found at {LIVE_PAIRS}")
    folder = tmp_path_factory.mktemp("pairs")
    sims = []
    for seed in SEEDS:
        out = folder / f"pair-{seed}.hdf5"
        r = cli("simulate", "--fish", "2", "--robot", "none", "--duration", "360", "--seed", str(seed),
                "--out", str(out))
        assert r.returncode == 0, r.stderr
        sims.append(str(out))
    r = cli("evaluate", *sims, "--against", *map(str, real), "--json", "--plots", str(folder / "plots"))
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    return {q["name"]: q for q in result["quantities"]}, folder


def test_evaluate_at_25_hz_without_resampling(evaluation):
    rows, folder = evaluation
    assert rows["speed"]["n_a"] > 0 and rows["speed"]["n_b"] > 0
    assert list((folder / "plots").glob("*.png"))


@pytest.mark.parametrize("name, limit", [("speed", 1.5), ("wall_distance", 1.2), ("heading_change", 0.6)])
def test_simulated_pairs_match_real_pairs(evaluation, name, limit):
    rows, _ = evaluation
    w = rows[name]["wasserstein"]
    print(f"{name}: Wasserstein {w:.3f} (limit {limit})")
    assert w <= limit
