"""Evaluation of two sets of tracks: distributions and Wasserstein distances."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
from scipy.stats import wasserstein_distance

from controller.analysis.evaluate import QUANTITIES, evaluate, follow_over_distance, resample_entity, write_plots
from controller.tracks import Entity, read_track
from tests.support.reference_data import live_pairs_reference, real_data, write_stand_in_pair

pytestmark = pytest.mark.slow  # `tankside evaluate` with its plots as a subprocess


def _write(path: Path, rate_hz: float, duration_s: float, shift_x: float = 0.0, seed: int = 0) -> Path:
    """Two fish on smooth wandering paths (no robot), robofish 1.0 as another tool writes it."""
    t = np.arange(0.0, duration_s, 1.0 / rate_hz)
    rng = np.random.default_rng(seed)
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = np.array([1, 0], np.int32)
        f.attrs["world_size_cm"] = np.array([100, 100], np.float32)
        s = f.create_group("samplings")
        s.attrs["default"] = f"{rate_hz:g} hz"
        s.create_group(f"{rate_hz:g} hz").attrs["frequency_hz"] = np.float32(rate_hz)
        for k in (1, 2):
            w1, w2, ph = rng.uniform(0.05, 0.2), rng.uniform(0.05, 0.2), rng.uniform(0, 6)
            x = 30 * np.sin(w1 * t + ph) + shift_x
            y = 30 * np.cos(w2 * t + 2 * ph)
            h = np.arctan2(np.gradient(y), np.gradient(x))
            g = f.create_group(f"entities/{k}")
            g.attrs["category"] = "fish"
            g["positions"] = np.stack([x, y], axis=1).astype(np.float32)
            g["orientations"] = np.stack([np.cos(h), np.sin(h)], axis=1).astype(np.float32)
    return path


def test_identical_sets_have_zero_distance(tmp_path):
    a = [read_track(_write(tmp_path / f"a{i}.hdf5", 25, 60, seed=i)) for i in range(2)]
    ev = evaluate(a, a)
    assert ev.rate_hz == 25.0 and ev.notes == []
    assert [r.name for r in ev.rows] == [q for q, _, _ in QUANTITIES]
    for r in ev.rows:
        assert r.wasserstein == 0.0, r.name
        assert r.n_a == r.n_b > 0
    # 2 files x 2 fish x 1500 samples; per-step quantities lose the first step of each fish
    assert ev.row("position_x").n_a == 6000 and ev.row("speed").n_a == 5996 and ev.row("iid").n_a == 3000


def test_shifted_positions_move_only_position_x(tmp_path):
    # every x shifted by 3 cm: the empirical distribution of x moves by 3 -> W = 3 exactly;
    # speed, heading change, iid and follow do not change (float32 storage: to 1e-3)
    a = [read_track(_write(tmp_path / "a.hdf5", 25, 60, seed=1))]
    b = [read_track(_write(tmp_path / "b.hdf5", 25, 60, seed=1, shift_x=3.0))]
    ev = evaluate(a, b)
    assert ev.row("position_x").wasserstein == pytest.approx(3.0, abs=1e-4)
    for name in ("speed", "heading_change", "iid", "follow", "position_y"):
        assert ev.row(name).wasserstein == pytest.approx(0.0, abs=1e-3), name
    assert ev.row("wall_distance").wasserstein > 0.1  # the shifted fish come closer to the right wall


def test_different_rates_are_resampled_to_the_lower(tmp_path):
    a = [read_track(_write(tmp_path / "a.hdf5", 25, 120, seed=2))]
    b = [read_track(_write(tmp_path / "b.hdf5", 20, 120, seed=2))]
    ev = evaluate(a, b)
    assert ev.rate_hz == 20.0 and "resampled to 20 Hz" in ev.notes[0]
    assert ev.row("speed").n_a == ev.row("speed").n_b  # same duration at the same rate
    # the same smooth paths: after resampling, the per-step distributions agree closely
    assert ev.row("speed").wasserstein < 0.05 and ev.row("heading_change").wasserstein < 0.05


def test_resample_entity_linear():
    e = Entity("f", "fish", np.array([[0.0, 0.0], [4.0, 8.0], [8.0, 0.0]]),
               np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0]]))
    r = resample_entity(e, 1.0, 2.0)  # samples at 0, 0.5, 1, 1.5, 2 s
    np.testing.assert_allclose(r.positions, [[0, 0], [2, 4], [4, 8], [6, 4], [8, 0]])
    s = np.sqrt(0.5)  # half-way between (1, 0) and (0, 1), normalised
    np.testing.assert_allclose(r.orientations[1], [s, s])


def test_follow_over_distance_bins():
    f = np.array([1.0, 3.0, -2.0, 5.0])
    d = np.array([1.0, 4.0, 7.0, 200.0])  # the last is beyond the bins
    m = follow_over_distance(f, d, bins=np.array([0.0, 5.0, 10.0, 15.0]))
    assert m[0] == 2.0 and m[1] == -2.0 and np.isnan(m[2])


def test_plots_written(tmp_path):
    a = [read_track(_write(tmp_path / "a.hdf5", 25, 30, seed=3))]
    b = [read_track(_write(tmp_path / "b.hdf5", 25, 30, seed=4))]
    paths = write_plots(evaluate(a, b), tmp_path / "plots")
    names = sorted(p.name for p in paths)
    assert names == sorted([f"{q}.png" for q, _, _ in QUANTITIES] + ["position_map.png", "follow_over_distance.png"])
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 2000


def test_evaluate_command(tmp_path):
    a = _write(tmp_path / "a.hdf5", 25, 30, seed=5)
    b = _write(tmp_path / "b.hdf5", 25, 30, seed=5, shift_x=2.0)
    r = subprocess.run([sys.executable, "-m", "server.cli", "evaluate", str(a), "--against", str(b),
                        "--json", "--plots", str(tmp_path / "p")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    w = {q["name"]: q["wasserstein"] for q in out["quantities"]}
    assert w["position_x"] == pytest.approx(2.0, abs=1e-4) and w["speed"] == pytest.approx(0.0, abs=1e-3)
    assert len(out["plots"]) == 9 and all(Path(p).is_file() for p in out["plots"])
    r = subprocess.run([sys.executable, "-m", "server.cli", "evaluate", str(a), "--against",
                        str(tmp_path / "missing.hdf5")], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip().count("\n") == 0 and "no such file" in r.stderr
    r = subprocess.run([sys.executable, "-m", "server.cli", "evaluate", str(a), "--against", str(b)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and r.stdout.splitlines()[0].split()[:2] == ["quantity", "unit"]


def test_real_live_pairs_against_each_other(tmp_path):
    """Two sets of real guppies differ, but little: halves of the data differ by about 1 cm/s in speed.
    On a plain clone: stand-in files in the real files' layout, their speeds and heading changes drawn from
    the reference's distributions, which evaluate must find again (tests/support/reference_data.py)."""
    files = real_data("live-pairs")
    if files:
        tracks = [read_track(p) for p in files]
        ev = evaluate(tracks[:4], tracks[4:])
        assert 0.1 < ev.row("speed").wasserstein < 3.0
        assert ev.row("heading_change").wasserstein < 1.0
        return
    ref = live_pairs_reference()
    files = [write_stand_in_pair(tmp_path / lay["name"], lay, ref, seed) for seed, lay in enumerate(ref["files"])]
    tracks = [read_track(p) for p in files]
    assert all(t.frequency_hz == 25.0 and [e.name for e in t.fish] == ["1", "2"] for t in tracks)
    ev = evaluate(tracks[:4], tracks[4:])
    assert 0.0 < ev.row("speed").wasserstein < 0.3 and ev.row("heading_change").wasserstein < 1.0
    for name, limit in (("speed", 0.3), ("heading_change", 1.0)):
        w = wasserstein_distance(ev.values_a[name], ref["quantities"][name]["quantiles"])
        assert w < limit, (name, w)
