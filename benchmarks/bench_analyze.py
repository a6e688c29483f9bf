"""Benchmark: `analyze` of a 10-minute track (15 000 steps at 25 Hz), target < 0.2 s, against the baseline
of just reading the same datasets with h5py (measured in the same run). Also the track writer's cost per
step (TrackWriter.append, target < 3 us, and the flushes, amortised per step).

Two files are measured: one of ours (phases and scores recorded: no recomputation) and the same
positions as a foreign robofish file (no /tankside: the scores are computed with score_arrays).
Times are CPU time of this process (time.process_time), best of --repeat runs.

    .venv/bin/python benchmarks/bench_analyze.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

from controller.analysis.summary import summarise
from controller.config import TanksideConfig
from controller.trial_log import Phase, Stage, StepRow
from controller.tracks import TrackWriter, read_track
from controller.world import Pose

N_STEPS = 15_000
DT = 0.04


def records(n: int, seed: int = 0) -> list[StepRow]:
    """A fish wandering in the tank, a robot near it, alternating approach (8 s) and lead (20 s) phases."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * DT
    fx = 35 * np.sin(t / 9.0) + rng.normal(0, 0.3, n)
    fy = 35 * np.sin(t / 13.0 + 1.0) + rng.normal(0, 0.3, n)
    rx, ry = np.clip(fx + 12 * np.cos(t / 5.0), -45, 45), np.clip(fy + 12 * np.sin(t / 5.0), -45, 45)
    follow = 0.5 + 0.3 * np.sin(t / 17.0)
    out = []
    for i in range(n):
        phase = Phase.APPROACH if (t[i] % 28.0) < 8.0 else Phase.LEAD
        out.append(StepRow(i, float(t[i]), Stage.TRIAL, phase, [Pose(float(fx[i]), float(fy[i]), 0.1 * i)],
                              Pose(float(rx[i]), float(ry[i]), 0.0), (float(rx[i]), float(ry[i])), 0.5, 0.45,
                              float(follow[i]), 1.0, [Pose(float(fx[i]), float(fy[i]), 0.0)],
                              Pose(float(rx[i]), float(ry[i]), 0.0), float(t[i])))
    return out


def write_ours(path: Path, recs: list[StepRow]) -> tuple[float, float]:
    """(append us/step, flush us/step amortised)."""
    w = TrackWriter(path, fish_names=["fish_1"], robot_name="robot_1", dt_s=DT, attrs={"mode": "competent"},
                    truth=True, flush_interval_s=1e9)
    t0 = time.process_time()
    for r in recs[:4000]:  # below the buffer limit: append only
        w.append(r)
    t_append = time.process_time() - t0
    t0 = time.process_time()
    w.flush()
    t_flush = time.process_time() - t0
    for r in recs[4000:]:
        w.append(r)
    w.close()
    return t_append / 4000 * 1e6, t_flush / 4000 * 1e6


def write_foreign(path: Path, ours: Path) -> None:
    t = read_track(ours)
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = np.array([1, 0], np.int32)
        f.create_group("samplings").attrs["default"] = "25 hz"
        f["samplings"].create_group("25 hz").attrs["frequency_hz"] = np.float32(25)
        for e in t.entities.values():
            g = f.create_group(f"entities/{e.name}")
            g.attrs["category"] = e.category
            g["positions"] = e.positions.astype(np.float32)
            g["orientations"] = e.orientations.astype(np.float32)


def baseline_read(path: Path) -> None:
    """Just h5py: open and read every dataset read_track reads."""
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                obj[()]
        f.visititems(visit)


def best(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cfg = TanksideConfig()
    recs = records(N_STEPS)
    with tempfile.TemporaryDirectory() as tmp:
        ours, foreign = Path(tmp) / "ours.hdf5", Path(tmp) / "foreign.hdf5"
        append_us, flush_us = write_ours(ours, recs)
        write_foreign(foreign, ours)
        summarise(read_track(ours), cfg)  # warm up imports and caches
        summarise(read_track(foreign), cfg)
        print(f"track writer: append {append_us:.2f} us/step (target < 3), flush {flush_us:.2f} us/step "
              f"amortised; together {append_us + flush_us:.2f} us/step")
        for label, path in (("ours", ours), ("foreign", foreign)):
            base = best(lambda: baseline_read(path), args.repeat)
            read = best(lambda: read_track(path), args.repeat)
            full = best(lambda: summarise(read_track(path), cfg), args.repeat)
            verdict = "OK" if full < 0.2 else "SLOW"
            print(f"analyze {label:7s} ({N_STEPS} steps, {N_STEPS * DT / 60:.0f} min): {full * 1e3:7.1f} ms "
                  f"[{verdict}, target < 200 ms]; read_track {read * 1e3:6.1f} ms; "
                  f"h5py read baseline {base * 1e3:6.1f} ms; ratio analyze/baseline {full / base:5.1f}")
        if not math.isfinite(append_us):
            raise SystemExit(1)


if __name__ == "__main__":
    main()
