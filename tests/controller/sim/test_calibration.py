"""Calibration of the simulated guppy against real pairs (docs/method.md §11): two simulated guppies without
the robot, compared with the real live-pair tracks at 25 Hz.

With the real files next to the checkout (tests/support/reference_data.py says where) the comparison is
`tankside evaluate` on the files; on a plain clone (or with TANKSIDE_NO_SHARED_DATA=1) the same simulated
values are compared with the quantiles kept in tests/support/data/reference_live_pairs.json, which give the same
Wasserstein distances to within the reference's ``quantile_error`` (checked below when the files are there).

Targets: Wasserstein distance of speed <= 1.5 cm/s, of distance to the wall <= 1.2 cm, of heading change
per step <= 0.6 degrees (two halves of the real data differ by about 0.8-1.4, 0.6-2.5 and 0.2-0.4 depending
on the split; gym-guppy's best fish reaches 3.1, 1.8 and 2.3).
"""

import json
import subprocess
import sys

import numpy as np
import pytest
from scipy.stats import wasserstein_distance

from controller.analysis.evaluate import set_values
from controller.tracks import read_track
from tests.support.reference_data import live_pairs_reference, real_data

pytestmark = pytest.mark.slow  # simulates the live pairs (about half a minute on a quiet machine)

SEEDS = range(8)  # pool at least 8 simulated pairs: the real pairs differ a lot from one another
LIMITS = [("speed", 1.5), ("wall_distance", 1.2), ("heading_change", 0.6)]


def cli(*args):
    return subprocess.run([sys.executable, "-m", "server.cli", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pairs")
    sims = []
    for seed in SEEDS:
        out = folder / f"pair-{seed}.hdf5"
        r = cli("simulate", "--fish", "2", "--robot", "none", "--duration", "360", "--seed", str(seed),
                "--out", str(out))
        assert r.returncode == 0, r.stderr
        sims.append(out)
    return sims, folder


@pytest.fixture(scope="module")
def evaluation(simulated):
    """Quantity name -> Wasserstein distance between the simulated pairs and the real ones."""
    sims, folder = simulated
    real = real_data("live-pairs")
    if real:
        r = cli("evaluate", *map(str, sims), "--against", *map(str, real), "--json", "--plots",
                str(folder / "plots"))
        assert r.returncode == 0, r.stderr
        rows = json.loads(r.stdout)["quantities"]
        assert list((folder / "plots").glob("*.png"))
        return {q["name"]: q["wasserstein"] for q in rows}, "files"
    ref = live_pairs_reference()["quantities"]
    values = set_values([read_track(p) for p in sims], 25.0, (100.0, 100.0))
    return {k: float(wasserstein_distance(values[k], ref[k]["quantiles"])) for k in ref}, "reference"


@pytest.mark.parametrize("name, limit", LIMITS)
def test_simulated_pairs_match_real_pairs(evaluation, name, limit):
    w, against = evaluation
    print(f"{name}: Wasserstein {w[name]:.3f} against the real {against} (limit {limit})")
    assert w[name] <= limit


def test_reference_quantiles_give_the_files_distances(simulated):
    """The fallback is only as good as the reference: against the quantiles, the simulated pairs' distances
    must be those against the full files to within the compression error."""
    real = real_data("live-pairs")
    if not real:
        pytest.skip("the real live-pair tracks are not next to the checkout (see tests/support/reference_data.py)")
    sims, _ = simulated
    ref = live_pairs_reference()["quantities"]
    v_sim = set_values([read_track(p) for p in sims], 25.0, (100.0, 100.0))
    v_real = set_values([read_track(p) for p in real], 25.0, (100.0, 100.0))
    for k, _ in LIMITS:
        full = wasserstein_distance(v_sim[k], v_real[k])
        compact = wasserstein_distance(v_sim[k], ref[k]["quantiles"])
        assert abs(full - compact) <= ref[k]["quantile_error"] + 1e-3, (k, full, compact)
        assert np.isfinite(full)
