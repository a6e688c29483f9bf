"""Benchmark: the results of a 46-trial experiment (23 competent, 23 fixed, 10-minute trials), as the
results route computes them (server/experiment_results.py ResultsCache), against targets of < 3 s cold
(every track read) and < 200 ms warm (the page reloaded, nothing changed), and the recompute after one
more trial ended (only its track read). Baseline measured in the same run: reading and summarising the
46 track files as `tankside stats` does.

The 46 track files are copies of --distinct simulated 600-s trials (default 8: simulating 46 would take
minutes and adds nothing, every file is read and analysed as its own). The database is a real SQLite file
migrated by Alembic. Times are wall-clock, best of --repeat runs (warm) or one run (cold).

    .venv/bin/python benchmarks/bench_results.py [--distinct 8] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
import time
from pathlib import Path

from sqlmodel import Session

from controller.analysis.results import DEFAULT_INCLUDE
from controller.analysis.summary import summarise
from controller.config import load_config
from controller.loop import run_unpaced, simulated_trial
from controller.tracks import read_track
from server import db
from server.experiment_results import ResultsCache
from server.models import BodySize, Experiment, Fish, Trial, utcnow

N_TRIALS = 46
WARM_TARGET_S = 0.2
COLD_TARGET_S = 3.0


def make_experiment(folder: Path, distinct: int, cfg) -> tuple[str, int, list[Path]]:
    sims = []
    for i in range(distinct):
        mode = "competent" if i % 2 == 0 else "fixed"
        p = folder / f"sim-{i}-{mode}.hdf5"
        run_unpaced(simulated_trial(cfg, mode, i, p))
        sims.append((mode, p))
    data = folder / "data"
    (data / "tracks").mkdir(parents=True)
    url = f"sqlite:///{data / 'tankside.sqlite'}"
    db.upgrade(url)
    engine = db.make_engine(url)
    files = []
    with Session(engine) as s:
        exp = Experiment(name="bench", control_mode="fixed")
        s.add(exp)
        s.commit()
        s.refresh(exp)
        for k in range(N_TRIALS + 1):  # the last one is added later ("one more trial ends")
            mode, src = sims[k % distinct]
            fish = Fish(tag=f"B{k}")
            s.add(fish)
            s.commit()
            s.refresh(fish)
            s.add(BodySize(fish_id=fish.id, standard_length_mm=25.0 + k % 9))
            rel = f"tracks/trial-{k + 1:05d}-{mode}.hdf5"
            shutil.copy(src, data / rel)
            files.append(data / rel)
            summary = json.loads(json.dumps(summarise(read_track(data / rel), cfg)))
            status = "completed" if k < N_TRIALS else "running"
            s.add(Trial(experiment_id=exp.id, fish_id=fish.id, mode=mode, status=status, seed=k, track_file=rel,
                        summary=summary if status == "completed" else None, started_at=utcnow()))
        s.commit()
        exp_id = exp.id
    engine.dispose()
    return url, exp_id, files


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--distinct", type=int, default=8, help="distinct simulated trials behind the 46 files")
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    cfg = load_config(None)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        t0 = time.perf_counter()
        url, exp_id, files = make_experiment(folder, args.distinct, cfg)
        print(f"set-up: {N_TRIALS} trials ({args.distinct} distinct 600-s simulations) in {time.perf_counter() - t0:.1f} s")
        engine = db.make_engine(url)
        data = folder / "data"

        t0 = time.perf_counter()
        for p in files[:N_TRIALS]:
            summarise(read_track(p), cfg)
        baseline = time.perf_counter() - t0

        cache = ResultsCache(cfg, data)
        with Session(engine) as s:
            exp = s.get(Experiment, exp_id)
            t0 = time.perf_counter()
            _fp, _rec, res = cache.get(s, exp, DEFAULT_INCLUDE)
            json.dumps(res, allow_nan=False)
            cold = time.perf_counter() - t0
            assert sum(res["N"].values()) == N_TRIALS, res["N"]
            warm = float("inf")
            for _ in range(args.repeat):
                t0 = time.perf_counter()
                _fp, _rec, res = cache.get(s, exp, DEFAULT_INCLUDE)
                json.dumps(res, allow_nan=False)
                warm = min(warm, time.perf_counter() - t0)
            # one more trial ends
            last = s.get(Trial, N_TRIALS + 1)
            last.status, last.ended_at = "completed", utcnow()
            last.summary = json.loads(json.dumps(summarise(read_track(files[-1]), cfg)))
            s.add(last)
            s.commit()
            reads = cache.extracts.reads
            t0 = time.perf_counter()
            _fp, _rec, res = cache.get(s, exp, DEFAULT_INCLUDE)
            json.dumps(res, allow_nan=False)
            after = time.perf_counter() - t0
            assert sum(res["N"].values()) == N_TRIALS + 1 and cache.extracts.reads == reads + 1
        engine.dispose()

    print(f"baseline: read + summarise {N_TRIALS} tracks        {baseline * 1000:8.1f} ms")
    print(f"results cold (every track read)            {cold * 1000:8.1f} ms   target < {COLD_TARGET_S * 1000:.0f} ms  "
          f"({cold / COLD_TARGET_S:.2f} of the target, {cold / baseline:.2f} x baseline)")
    print(f"results warm (nothing changed)             {warm * 1000:8.1f} ms   target < {WARM_TARGET_S * 1000:.0f} ms  "
          f"({warm / WARM_TARGET_S:.2f} of the target, {warm / baseline:.3f} x baseline)")
    print(f"results after one more trial ended         {after * 1000:8.1f} ms   (one track read; "
          f"{after / baseline:.3f} x baseline)")


if __name__ == "__main__":
    main()
