"""Benchmark: in-silico trials per second, the sweep of `tankside insilico` today against the way it ran before
(issue 11: 1000 ten-minute trials in under 60 s on 2 cores).

Both run the same alternating competent / fixed trials of the protocol's full timeline (acclimatisation,
emergence from the start box, a 600 s trial) on the same number of processes, in the same run:

- baseline, the former `insilico`: a ProcessPoolExecutor, one task per trial, every trial writes its track
  file (to a temporary folder) and its summary is read back from the file;
- sweep: controller.sweeps on a Dask LocalCluster, chunks of trials, summaries from memory (no file).

The summaries of both are checked to be equal, then trials/s, the ratio and the time 1000 trials would
take are printed, with a breakdown of one trial on one core (stepping the timeline, the summary).

    .venv/bin/python benchmarks/bench_insilico.py [--trials 40] [--workers 2]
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


def sweep(cfg, specs, workers: int) -> tuple[float, float, list[dict]]:
    t0 = time.perf_counter()
    with sweep_client(workers=workers) as client:
        t1 = time.perf_counter()
        out = run_trials(cfg, specs, client=client)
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
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    cfg = load_config()
    specs = plan_trials("fixed", args.trials, 1000, None)
    print(f"{args.trials} trials (competent / fixed alternating, {cfg.protocol.trial_duration_s:.0f} s trial "
          f"after acclimatisation and emergence), {args.workers} processes, {os.cpu_count()} cores")
    tb, base = baseline(cfg, specs, args.workers)
    ts, startup, fast = sweep(cfg, specs, args.workers)
    strip = lambda rows: [{k: v for k, v in r.items()} for r in rows]  # noqa: E731
    same = strip(base) == strip(fast)
    print(f"baseline (former insilico)  : {tb:7.2f} s   {args.trials / tb:6.2f} trials/s   "
          f"1000 trials ~ {1000 * tb / args.trials:6.0f} s")
    print(f"sweep (Dask, from memory)   : {ts:7.2f} s   {args.trials / ts:6.2f} trials/s   "
          f"1000 trials ~ {1000 * (ts - startup) / args.trials + startup:6.0f} s   (cluster start {startup:.1f} s)")
    print(f"speed-up sweep / baseline   : {tb / ts:7.2f} x   summaries equal: {same}")
    steps, t_steps, t_sum = one_trial_breakdown(cfg, 7)
    print(f"one trial on one core       : {steps} steps {t_steps:.3f} s ({t_steps / steps * 1e6:.1f} us/step), "
          f"summary from memory {t_sum * 1e3:.1f} ms")
    need = 60.0 * args.workers / 1000
    print(f"target 1000 trials < 60 s   : needs <= {need:.3f} s per trial per core; today "
          f"{t_steps + t_sum:.3f} s ({(t_steps + t_sum) / need:.1f} x too slow)")


if __name__ == "__main__":
    main()
