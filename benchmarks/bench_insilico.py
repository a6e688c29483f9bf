"""Benchmark: in-silico trials per second, `tankside insilico` today against the way it ran before
(the target: 1000 ten-minute trials in under 15 s on 2 cores).

All run alternating competent / fixed trials of the protocol's full timeline (acclimatisation, emergence
from the start box, a 600 s trial) on the same number of processes, in the same run:

- baseline, the former `insilico`: a ProcessPoolExecutor, one task per trial, every trial stepped by
  TrialRun in Python, writing its track file (to a temporary folder), its summary read back from the file;
- python sweep: controller.sweeps on a Dask LocalCluster, TrialRun in Python, summaries from memory;
- compiled sweep (today's default): the same sweep with the trials in the numba kernel
  (controller.sim.compiled_trial), on ``--fast-trials`` trials (default 1000).

The summaries of the three are checked to be equal on the common trials; trials/s, the ratios and the
time 1000 trials take are printed (the baseline's extrapolated from its --trials).

    .venv/bin/python benchmarks/bench_insilico.py [--trials 20] [--fast-trials 1000] [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import time
from concurrent.futures import ProcessPoolExecutor

from controller.config import config_from_dict, config_to_dict, load_config
from controller.insilico import TrialSpec, plan_trials, run_trials
from controller.loop import run_unpaced, simulated_trial
from controller.sweeps import sweep_client


def _baseline_trial(args: tuple[dict, TrialSpec]) -> dict:
    cfg_dict, spec = args
    run = simulated_trial(config_from_dict(cfg_dict), spec.mode, spec.seed, None)
    try:
        summary = run_unpaced(run) or {}
    finally:
        run.cleanup()
    summary["trial_index"] = spec.index
    summary["seed"] = spec.seed
    return summary


def baseline(cfg, specs, workers: int) -> tuple[float, list[dict]]:
    cfg_dict = config_to_dict(cfg)
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=workers) as pool:
        out = list(pool.map(_baseline_trial, [(cfg_dict, s) for s in specs], chunksize=1))
    return time.perf_counter() - t0, out


def sweep(cfg, specs, workers: int, engine: str) -> tuple[float, float, list[dict]]:
    """(total s, of which cluster start-up s, summaries)."""
    t0 = time.perf_counter()
    with sweep_client(workers=workers) as client:
        t1 = time.perf_counter()
        out = run_trials(cfg, specs, client=client, engine=engine)
    return time.perf_counter() - t0, t1 - t0, out


def one_trial_breakdown(cfg, seed: int) -> tuple[int, float, float]:
    from controller.analysis.summary import summarise

    run = simulated_trial(cfg, "competent", seed, None, in_memory=True)
    summarise(run.writer.track(), cfg)  # warm: imports
    t0 = time.perf_counter()
    step = run.step
    while not run.done:
        step()
    t1 = time.perf_counter()
    summarise(run.writer.track(), cfg)
    return run.step_index, t1 - t0, time.perf_counter() - t1


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=20, help="trials of the baseline and the python sweep")
    ap.add_argument("--fast-trials", type=int, default=1000, help="trials of the compiled sweep")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    cfg = load_config()
    t0 = time.perf_counter()
    run_trials(cfg, plan_trials("fixed", 2, 0, None), engine="compiled")  # compile or load numba's cache
    warm = time.perf_counter() - t0
    specs = plan_trials("fixed", args.trials, 1000, None)
    fast_specs = plan_trials("fixed", max(args.fast_trials, args.trials), 1000, None)
    print(f"competent / fixed alternating, {cfg.protocol.trial_duration_s:.0f} s trials after acclimatisation "
          f"and emergence, {args.workers} processes, {os.cpu_count()} cores (numba compile or cache load "
          f"{warm:.1f} s, before timing)")
    tb, base = baseline(cfg, specs, args.workers)
    tp, start_p, py = sweep(cfg, specs, args.workers, "python")
    tc, start_c, fast = sweep(cfg, fast_specs, args.workers, "compiled")
    n, nf = args.trials, len(fast_specs)
    same = base == py == fast[:n]
    rows = [("baseline (former insilico)", n, tb, 0.0), ("python sweep, from memory", n, tp, start_p),
            ("compiled sweep (default)", nf, tc, start_c)]
    for name, k, t, start in rows:
        per_1000 = 1000 * (t - start) / k + start
        print(f"{name:<28}: {k:5d} trials {t:8.2f} s  {k / t:8.2f} trials/s   1000 trials: {per_1000:7.1f} s"
              + (f"  (cluster start {start:.1f} s)" if start else ""))
    print(f"speed-up compiled / baseline: {(nf / tc) / (n / tb):7.1f} x   compiled / python sweep: "
          f"{(nf / tc) / (n / tp):6.1f} x   summaries equal on the first {n}: {same}")
    steps, t_steps, t_sum = one_trial_breakdown(cfg, 7)
    print(f"one trial in Python, one core: {steps} steps {t_steps:.3f} s ({t_steps / steps * 1e6:.1f} us/step), "
          f"summary from memory {t_sum * 1e3:.1f} ms")
    print(f"target: 1000 trials in under 15 s on {args.workers} processes; compiled: "
          f"{1000 * (tc - start_c) / nf + start_c:.1f} s")


if __name__ == "__main__":
    main()
