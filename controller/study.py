"""A planned study in silico, as a lab runs it (docs/method.md §2, §4, §9): pre-trials, then one experiment.

1. **Pre-trials**: ``pretrials`` fish, competent mode only. Every carefulness value of their trials, counted
   into the 10 bins of docs/method.md §4, is the reference distribution; its mean is the fixed mode's
   value (the paper: 20 fish, mean 0.528).
2. **The experiment** (1: competent vs fixed, 2: competent vs random, 3: competent vs inverse) with ``fish``
   new fish, modes alternating (competent first), each fish tested once; the fixed and random modes use
   the pre-trials' reference (with ``pretrials=0``, the configured ``[carefulness]`` values).

Fish seeds: pre-trial i simulates the population's fish ``seed + i``, experiment fish j the fish
``seed + pretrials + j``; so the same seed gives the same study wherever and on how many workers it runs.
The results of both parts are the experiment results object of controller.analysis.results (the same
code as the service's results and `tankside report`).
"""

from __future__ import annotations

from pathlib import Path

from controller.analysis.results import experiment_results
from controller.analysis.trial_record import TrialRecord
from controller.config import TanksideConfig, config_from_dict, config_to_dict
from controller.insilico import TrialSpec, plan_trials, run_trials
from controller.modes import Mode
from controller.statuses import TrialStatus

EXPERIMENT_CONTROLS = {1: Mode.FIXED, 2: Mode.RANDOM, 3: Mode.INVERSE}
PAPER_FISH = {1: 46, 2: 40, 3: 40}  # experiments 1 and 2 as in the paper; 3 as experiment 2
PAPER_PRETRIALS = 20


def plan_study(experiment: int, fish: int, pretrials: int, seed: int,
               out_dir: str | Path | None = None, control: str | None = None) -> tuple[list[TrialSpec], list[TrialSpec]]:
    """(pre-trial specs, experiment specs); track files under ``out_dir``/pretrials and /experiment-N.
    ``control``: a leader in place of the experiment's control mode."""
    control = control or EXPERIMENT_CONTROLS[experiment]
    pre_dir = Path(out_dir) / "pretrials" if out_dir else None
    exp_dir = Path(out_dir) / f"experiment-{experiment}" if out_dir else None
    for d in (pre_dir, exp_dir):
        if d is not None:
            d.mkdir(parents=True, exist_ok=True)
    pre = [TrialSpec(i, Mode.COMPETENT, seed + i,
                     str(pre_dir / f"pretrial-{i:04d}-seed{seed + i}.hdf5") if pre_dir else None)
           for i in range(pretrials)]
    return pre, plan_trials(control, fish, seed + pretrials, exp_dir)


def trial_records(results: list[dict]) -> list[TrialRecord]:
    """run_trial's {"summary", "series", "body_size_mm"} records as controller.analysis.results wants them."""
    out = []
    for r in results:
        s = r["summary"]
        out.append(TrialRecord(trial_id=s["trial_index"] + 1, fish_tag=f"seed {s['seed']}",
                               body_size_mm=r.get("body_size_mm"), mode=s.get("mode"),
                               status=s.get("status") or TrialStatus.ABORTED, summary=s if s.get("mode") else None,
                               series=r.get("series"), problem=None))
    return out


def with_reference(cfg: TanksideConfig, distribution: list[float] | None, mean: float | None) -> TanksideConfig:
    """``cfg`` with the fixed value and the reference distribution of the pre-trials (unchanged if None)."""
    if distribution is None or mean is None:
        return cfg
    d = config_to_dict(cfg)
    d["carefulness"]["fixed_value"] = float(mean)
    d["carefulness"]["reference_distribution"] = [float(w) for w in distribution]
    return config_from_dict(d)


def run_study(cfg: TanksideConfig, experiment: int, fish: int, *, pretrials: int = PAPER_PRETRIALS, seed: int = 0,
              client=None, chunk: int | None = None, progress: bool = False,
              out_dir: str | Path | None = None, engine: str = "auto", control: str | None = None) -> dict:
    """Pre-trials, then the experiment, on ``client`` (a Dask client; None: in this process).
    ``control``: a leader in place of the experiment's control mode (docs/leaders.md).

    Returns {"experiment", "control", "fish", "pretrials", "seed", "reference": {"source", "mean",
    "distribution"}, "pretrial_results": results object | None, "results": results object, "records":
    {"pretrials": [...], "experiment": [...]}} (``records``: the trial records with their figure arrays,
    for the report; not part of the printed study)."""
    if experiment not in EXPERIMENT_CONTROLS:
        raise ValueError(f"experiment must be one of 1, 2, 3, got {experiment}")
    control = control or EXPERIMENT_CONTROLS[experiment]
    pre_specs, exp_specs = plan_study(experiment, fish, pretrials, seed, out_dir, control)
    pre_results = None
    pre_records: list[dict] = []
    if pre_specs:
        pre = run_trials(cfg, pre_specs, client=client, chunk=chunk, progress=progress, series=True,
                         engine=engine)
        pre_records = trial_records(pre)
        pre_results = experiment_results(pre_records, [Mode.COMPETENT], kind="pretrial")
    dist = pre_results.get("reference_distribution") if pre_results else None
    mean = pre_results.get("reference_mean") if pre_results else None
    exp_cfg = with_reference(cfg, dist, mean)
    c = exp_cfg.carefulness
    reference = {"source": "pretrials" if dist is not None else "configuration",
                 "mean": float(c.fixed_value), "distribution": [float(w) for w in c.reference_distribution]}
    trials = run_trials(exp_cfg, exp_specs, client=client, chunk=chunk, progress=progress, series=True,
                         engine=engine)
    records = trial_records(trials)
    results = experiment_results(records, [Mode.COMPETENT, control])
    return {"experiment": experiment, "control": control, "fish": fish, "pretrials": pretrials, "seed": seed,
            "reference": reference, "pretrial_results": pre_results, "results": results,
            "records": {"pretrials": pre_records, "experiment": records}}
