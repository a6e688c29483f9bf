"""In-silico experiments: many simulated trials of the competent mode against a control mode.

Like the paper's experiments (docs/method.md §2, 8, 9): trials alternate between the competent mode and the
control mode, each simulated fish (one seed of the population) is tested once, and the two treatments
are compared with the docs/method.md §8 statistics. Trials run in parallel worker processes; the result does not
depend on the number of workers (every trial's seed is fixed by its index).
"""

from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from controller.analysis.stats import compare_treatments
from controller.config import TanksideConfig, config_from_dict, config_to_dict
from controller.loop import run_unpaced, simulated_trial


@dataclass(frozen=True)
class TrialSpec:
    index: int
    mode: str
    seed: int
    track_path: str | None


def plan_trials(control: str, n_trials: int, seed: int, out_dir: str | Path | None) -> list[TrialSpec]:
    """Alternate competent / control (competent first); trial i gets fish seed ``seed + i``."""
    specs = []
    for i in range(n_trials):
        mode = "competent" if i % 2 == 0 else control
        path = str(Path(out_dir) / f"trial-{i:04d}-{mode}-seed{seed + i}.hdf5") if out_dir else None
        specs.append(TrialSpec(i, mode, seed + i, path))
    return specs


def _run(args: tuple[dict, TrialSpec]) -> dict:
    cfg_dict, spec = args
    cfg = config_from_dict(cfg_dict)
    run = simulated_trial(cfg, spec.mode, spec.seed, spec.track_path)
    try:
        summary = run_unpaced(run) or {}
    finally:
        run.cleanup()
    summary["trial_index"] = spec.index
    summary["seed"] = spec.seed
    return summary


def run_experiment(cfg: TanksideConfig, control: str, n_trials: int, *, seed: int = 0,
                   workers: int | None = None, out_dir: str | Path | None = None) -> dict:
    """Run the trials and compare the treatments. Returns {"trials": [...], "comparison": {...}}."""
    if out_dir:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    specs = plan_trials(control, n_trials, seed, out_dir)
    cfg_dict = config_to_dict(cfg)
    workers = max(1, min(workers or os.cpu_count() or 1, len(specs)))
    if workers == 1:
        summaries = [_run((cfg_dict, s)) for s in specs]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            summaries = list(pool.map(_run, [(cfg_dict, s) for s in specs], chunksize=1))
    competent = [s for s in summaries if s["mode"] == "competent"]
    controls = [s for s in summaries if s["mode"] == control]
    comparison = compare_treatments(competent, controls) if competent and controls else {}
    return {"control": control, "trials": summaries, "comparison": comparison}
