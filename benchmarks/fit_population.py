"""Fit the simulated guppy's response to the replica to the paper's experiment 1; predict experiment 2.

The population (docs/guppy-model.md, "Fitting the response to the replica") is fitted to
  - the per-trial medians of experiment 1 (competent vs fixed, docs/method.md §9): carefulness, approach
    duration and count, avoidance score, mean follow episode, the robot's speed in approach;
  - the pooled figures: following 27 % of the trial time, 104 of 197 episodes (74 % of the following time)
    beginning in the first 3 minutes; pooled here over the simulated experiment-1 trials;
  - the pre-trials' reference distribution of the competent robot's carefulness (docs/method.md §4),
    compared with the competent trials' carefulness over all their steps;
and experiment 2 (competent vs random) is then predicted without refitting.

Only the ``[guppy]`` parameters of the response to the replica are searched (interest, following,
keeping away, avoidance, wariness); the swimming kinematics stay as fitted to the live pairs.

  python benchmarks/fit_population.py                      # 46 + 40 fresh trials, the side-by-side table
  python benchmarks/fit_population.py --set guppy.interest_mean=0.8 --trials 20 --experiments E1
  python benchmarks/fit_population.py --optimise 300 --log fit.jsonl  # the search, then validation seeds
  python benchmarks/fit_population.py --optimise 400 --trials 138 --objective studies  # against paper-sized studies

Trial seeds: the table uses fresh seeds (default --seed 500000); the search uses --search-seed (default
0, the same 46 fish for every candidate) and its validation --validation-seed (900000, 910000), disjoint
from them. Every trial is one fish of the seeded population (controller.insilico.plan_trials).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from controller.analysis import paper_reference as paper  # noqa: E402
from controller.config import config_from_dict, config_to_dict, load_config  # noqa: E402
from controller.insilico import plan_trials  # noqa: E402
from controller.trial_log import Stage  # noqa: E402
from fit_tables import (COUNTED, DIRECTION_TARGET_OTHERS, DIRECTION_TARGETS, MEASURES,  # noqa: E402
                        careful_distribution, histogram_distance, medians, paper_sized_checks, pooled,
                        studies_table, table)


# the search space: (key, low, high, log scale)
SPACE = (
    ("interest_mean", 0.4, 0.9, False),
    ("habituation_median_s", 60.0, 600.0, True),
    ("interest_floor", 0.02, 0.4, True),
    ("follow_start_rate_per_s", 0.05, 0.8, True),
    ("follow_stop_rate_per_s", 0.001, 0.1, True),
    ("idle_attraction", 0.1, 3.0, True),
    ("keep_away_cm", 2.0, 20.0, True),
    ("keep_away_gain", 0.05, 4.0, True),
    ("keep_away_speed_cm_s", 2.0, 10.0, True),
    ("tolerance_shy_cm_s", 1.0, 10.0, True),
    ("tolerance_bold_cm_s", 8.0, 35.0, True),
    ("zone_radius_cm", 6.0, 35.0, True),
    ("escape_rate_per_s", 0.3, 6.0, True),
    ("zone_escape_rate_per_s", 0.1, 1.0, True),
    ("zone_escape_speed_cm_s", 0.3, 30.0, True),
    ("flee_duration_s", 0.5, 12.0, True),
    ("wariness_gain", 0.05, 0.6, True),
    ("wariness_decay_s", 60.0, 1800.0, True),
    ("wariness_sensitisation", -0.9, 8.0, False),
    ("replica_attraction_gamma", 0.4, 2.0, True),
    ("follow_speed_max_cm_s", 12.0, 25.0, True),
    ("boldness_concentration", 1.5, 8.0, True),
    ("follow_speed_match", 0.3, 1.0, False),
    ("follow_distance_cm", 6.0, 10.0, False),
    ("interest_concentration", 1.0, 10.0, True),
    ("zone_factor_initial", 0.25, 1.0, True),
    ("threat_speed_scale_cm_s", 1.5, 20.0, True),
    ("zone_intrusion_speed_cm_s", 0.5, 15.0, True),
    ("zone_factor_min", 0.15, 0.7, True),
    ("threat_range_cm", 6.0, 45.0, True),
    ("directness_power", 0.5, 4.0, True),
    ("flee_speed_cm_s", 6.0, 20.0, True),
    ("follow_gain_per_s", 0.1, 3.0, True),
    ("replica_alignment_gamma", 0.02, 1.2, True),
    ("replica_range_cm", 25.0, 60.0, True),
    ("escape_refractory_s", 0.3, 10.0, True),
    ("wariness_slowing", 0.0, 0.95, False),
    ("follow_interest_power", 1.0, 3.0, False),
    ("follow_join_gain", 0.0, 30.0, False),
    ("idle_pause_factor", 1.0, 8.0, True),
    ("idle_pause_length_factor", 1.0, 6.0, True),
    ("follow_pause_after_escape_s", 0.5, 60.0, True),
    ("freeze_chance_per_kick", 0.0, 0.4, False),
    ("unease_gain_per_s", 0.5, 100.0, True),
    ("unease_range_cm", 8.0, 40.0, True),
    ("unease_decay_s", 10.0, 600.0, True),
    ("unease_power", 1.0, 12.0, True),
    ("unease_initial", 0.0, 1.0, False),
    ("welcome_speed_cm_s", 3.0, 20.0, True),
    ("welcome_gain", 0.0, 6.0, False),
    ("welcome_kick_speed_cm_s", 0.0, 30.0, False),
    ("welcome_unease_power", 0.0, 8.0, False),
    ("welcome_crossing_power", 0.0, 4.0, False),
    ("follow_escape_factor", 0.0, 1.0, False),
)


def _careful_hist(carefulness: np.ndarray, stage: np.ndarray) -> list[int]:
    """Counts of the trial proper's carefulness values in the bins [0, .1], (.1, .2], ... (.9, 1]."""
    a = np.asarray(carefulness, dtype=float)[np.asarray(stage) == Stage.TRIAL]
    a = a[np.isfinite(a)]
    k = np.clip(np.ceil(a * 10).astype(int) - 1, 0, 9)
    return np.bincount(k, minlength=10).tolist()


def _trial(args: tuple[dict, str, int, str]) -> dict:
    """One simulated trial: its summary plus the carefulness histogram over the trial proper.

    engine "compiled": the numba kernel (controller.sim.compiled_trial, the same summary as the Python
    path, about 20 times faster); "python": TrialRun stepped in Python, read back from its track file."""
    from controller.loop import run_unpaced, simulated_trial

    cfg_dict, mode, seed, engine = args
    cfg = config_from_dict(cfg_dict)
    if engine == "compiled":
        from controller.analysis.summary import summarise
        from controller.sim import compiled_trial

        run, rec = compiled_trial.run_seeded(cfg, mode, seed)
        s = summarise(compiled_trial.compiled_track(run, rec), cfg) or {}
        s["careful_hist"] = _careful_hist(rec["carefulness"], rec["stage"])
        s["seed"] = seed
        return s
    from controller.tracks import read_track

    run = simulated_trial(cfg, mode, seed, None)
    try:
        s = run_unpaced(run) or {}
        tr = read_track(run.track_path)
        s["careful_hist"] = _careful_hist(tr.tankside["carefulness"], tr.tankside["stage"])
    finally:
        run.cleanup()
    s["seed"] = seed
    return s


ENGINE = "compiled"


def simulate(cfg, control: str, n_trials: int, seed: int, pool) -> list[dict]:
    specs = plan_trials(control, n_trials, seed, None)
    d = config_to_dict(cfg)
    return list(pool.map(_trial, [(d, s.mode, s.seed, ENGINE) for s in specs], chunksize=2))


def _err(key: str, sim: float | None, ref: float, tol: tuple[float, float]) -> float:
    """Error in units of the tolerance (1 = on the bound)."""
    if sim is None:
        return 3.0
    return abs(sim - ref) / paper.target_half_width(key, ref, tol)


def objective(trials: list[dict]) -> tuple[float, dict]:
    """Sum of squared errors (in tolerance units) over E1's medians, the pooled figures and the reference
    carefulness distribution, plus a penalty for a competent-vs-fixed difference in the wrong direction."""
    ref = paper.EXPERIMENTS["E1"]
    parts = {}
    sim = {m: medians(trials, m) for m in ("competent", "fixed")}
    for mode in ("competent", "fixed"):
        for key, _ in MEASURES:
            if paper.constant_by_design(key, mode):
                continue  # constant 0.528: no information
            e = _err(key, sim[mode][key], ref[mode][key], paper.FITTED_TOLERANCE)
            if key == "follow_mean_s" and mode == "fixed":
                # per-trial means are 0 or >= 8 s (episodes last at least 8 s): 0..8 s is as close as it gets
                v = sim[mode][key]
                e = 0.0 if v is not None and v <= 8.0 else _err(key, v, 8.0, paper.FITTED_TOLERANCE)
            parts[f"{mode}.{key}"] = e
    for key, _ in MEASURES:
        c, f = sim["competent"][key], sim["fixed"][key]
        rc, rf = ref["competent"][key], ref["fixed"][key]
        if c is not None and f is not None and (c - f) * (rc - rf) <= 0:
            parts[f"direction.{key}"] = 2.0
    return _with_pooled(trials, parts)


def _with_pooled(trials: list[dict], parts: dict) -> tuple[float, dict]:
    """``parts`` with the terms both objectives share (the pooled figures and the reference carefulness), and
    the objective: the sum of the squared terms."""
    pool = pooled(trials)
    parts["pooled.follow_fraction"] = abs(pool["follow_fraction"] - paper.FOLLOW_FRACTION) / 0.07
    parts["pooled.episodes_first_3_min"] = abs(pool["episodes_first_3_min"] - paper.EPISODES_FIRST_3_MIN) / 0.1
    parts["reference_carefulness"] = histogram_distance(
        careful_distribution(trials), paper.CAREFULNESS_REFERENCE) / 0.07
    return float(sum(e * e for e in parts.values())), parts


STUDIES_REPLICATES = 500  # --objective studies: paper-sized studies per candidate (a fixed seed: common numbers)
DIRECTION_UNIT = 0.2  # --objective studies: a direction share this far below its target is one unit of error


def objective_studies(trials: list[dict]) -> tuple[float, dict]:
    """The issue's criterion on E1 as an objective (``--objective studies``): for each of E1's 9 counted medians,
    how far the paper's median lies from the simulated population's in units of the spread of paper-sized
    studies towards it (the population's median to the edge of the central 95 % of the studies' medians on the
    paper's side: 1 = on the edge, inside below 1); for each of E1's four differences, how far the share of
    studies with the paper's sign falls short of the issue's target, in units of DIRECTION_UNIT (0 when met);
    the pooled figures and the reference carefulness as in ``objective``. The approaches weigh here by how far
    a study could stray, not by 25 % of the paper's median."""
    checks = paper_sized_checks({"E1": trials}, STUDIES_REPLICATES, 0)
    parts: dict = {}
    for key in COUNTED:
        c = checks.get(("E1", key))
        for mode, name in (("competent", "competent"), ("control", "fixed")):
            if paper.constant_by_design(key, name):
                continue
            ref = paper.EXPERIMENTS["E1"][name][key]
            if c is None:
                parts[f"{name}.{key}"] = 3.0
                continue
            r = c[mode]
            pop = r["population"]
            side = (r["hi"] - pop) if ref > pop else (pop - r["lo"])
            parts[f"{name}.{key}"] = abs(ref - pop) / side if side > 1e-9 else (0.0 if ref == pop else 3.0)
        if c is not None and c["direction"] is not None:
            want = DIRECTION_TARGETS.get(("E1", key), DIRECTION_TARGET_OTHERS)
            parts[f"direction.{key}"] = max(0.0, want - c["direction"]) / DIRECTION_UNIT
    return _with_pooled(trials, parts)


OBJECTIVES = {"tolerance": objective, "studies": objective_studies}
OBJECTIVE = objective


def _parse_set(items: list[str]) -> dict:
    out: dict = {}
    for it in items:
        key, _, val = it.partition("=")
        sect, _, name = key.partition(".")
        out.setdefault(sect, {})[name] = json.loads(val)
    return out


def score(parts: dict) -> float:
    """The search's objective: the squared errors in tolerance units up to 3 (3^2), then half a unit per unit
    beyond (a term far off cannot outweigh the others, but the search still sees it come nearer), plus 3 per
    term outside its target (1 tolerance unit) -- it counts the targets missed first, then how far."""
    return float(sum(min(e, 3.0) ** 2 + 0.5 * max(0.0, e - 3.0) + (3.0 if e > 1.0 else 0.0) for e in parts.values()))


def _to_unit(params: dict) -> np.ndarray:
    u = []
    for key, lo, hi, log in SPACE:
        v = min(max(params[key], lo), hi)
        u.append(math.log(v / lo) / math.log(hi / lo) if log else (v - lo) / (hi - lo))
    return np.asarray(u)


def _from_unit(u: np.ndarray) -> dict:
    out = {}
    for (key, lo, hi, log), x in zip(SPACE, np.clip(u, 0.0, 1.0)):
        out[key] = float(lo * math.exp(x * math.log(hi / lo)) if log else lo + x * (hi - lo))
    if "tolerance_bold_cm_s" in out and "tolerance_shy_cm_s" in out:  # both searched (--only may leave one out)
        if out["tolerance_bold_cm_s"] < out["tolerance_shy_cm_s"]:
            out["tolerance_bold_cm_s"] = out["tolerance_shy_cm_s"]
    return out


def _with(cfg, params: dict):
    d = config_to_dict(cfg)
    return config_from_dict({**d, "guppy": {**d["guppy"], **params}})


def optimise(cfg, args, pool) -> list[tuple[float, dict]]:
    """Noise-aware search over SPACE on experiment 1 with common random numbers: every candidate is run on
    the same block of fish seeds (--search-seed, --trials, default the paper's 46), so two candidates
    differ by their parameters, not by the fish drawn. Generation 0 is the defaults plus a Latin hypercube
    within +-scale of the unit box around them; each later generation samples a Gaussian fitted to the
    best half-generation of all candidates so far (mean and covariance, a cross-entropy / CMA-like update, the
    step never below 0.03 per unit). Returns (objective, parameters) of every candidate, best first."""
    from scipy.stats import qmc

    n = args.trials or paper.TRIALS["E1"]
    base = {k: getattr(cfg.guppy, k) for k, *_ in SPACE}
    u0 = _to_unit(base)
    dim = len(SPACE)
    lam = args.generation
    rng = np.random.default_rng(args.search_seed + 7)
    done: list[tuple[float, dict, np.ndarray]] = []
    t0 = time.perf_counter()

    def evaluate(u: np.ndarray) -> None:
        params = base if u is None else _from_unit(u)
        trials = simulate(_with(cfg, params), "fixed", n, args.search_seed, pool)
        obj, parts = OBJECTIVE(trials)
        sc = score(parts)
        done.append((sc, params, _to_unit(params)))
        met = sum(1 for e in parts.values() if e <= 1.0)
        if args.log:
            with args.log.open("a") as fh:
                fh.write(json.dumps({"score": sc, "objective": obj, "met": met, "params": params,
                                     "parts": parts}) + "\n")
        best = min(d[0] for d in done)
        print(f"{len(done):4d} score {sc:7.1f} (sq. sum {obj:7.1f}, {met}/{len(parts)} terms met)"
              f"{'  <- best' if sc == best else ''}  ({time.perf_counter() - t0:.0f} s)", flush=True)

    if args.resume and args.log and args.log.exists():  # the candidates of an earlier run on the same seeds
        for line in args.log.read_text().splitlines():
            r = json.loads(line)
            done.append((r["score"], r["params"], _to_unit(r["params"])))
        print(f"resumed {len(done)} candidates from {args.log}", flush=True)
    else:
        evaluate(None)
        lhs = qmc.LatinHypercube(d=dim, seed=args.search_seed).random(lam * 2 - 1)
        for x in lhs:
            evaluate(u0 + (2.0 * x - 1.0) * args.scale)
    while len(done) < args.optimise:
        ranked = sorted(done, key=lambda d: d[0])
        elite = np.array([d[2] for d in ranked[:max(6, lam // 2)]])
        w = np.log(len(elite) + 1.0) - np.log(np.arange(1, len(elite) + 1))
        w /= w.sum()
        mean = w @ elite
        cov = np.cov(elite.T, aweights=w) + np.eye(dim) * 0.03 ** 2
        for _ in range(min(lam, args.optimise - len(done))):
            evaluate(rng.multivariate_normal(mean, cov))
    return [(sc, params) for sc, params, _ in sorted(done, key=lambda d: d[0])]


def validate(cfg, candidates: list[dict], args, pool) -> list[tuple[float, dict, dict]]:
    """Each candidate on fresh validation seeds (--validation-blocks blocks of --trials experiment-1 trials,
    default the paper's 46, from --validation-seed, 10000 apart): its mean score over the blocks and the first block's parts, best first."""
    out = []
    for params in candidates:
        scores, met = [], []
        for b in range(args.validation_blocks):
            trials = simulate(_with(cfg, params), "fixed", args.trials or paper.TRIALS["E1"],
                              args.validation_seed + 10_000 * b, pool)
            _, parts = OBJECTIVE(trials)
            scores.append(score(parts))
            met.append(sum(1 for e in parts.values() if e <= 1.0))
            if b == 0:
                first = parts
        out.append((float(np.mean(scores)), params, first))
        print(f"validation score {out[-1][0]:7.1f} (blocks: {', '.join(f'{x:.1f}' for x in scores)}; "
              f"terms met: {', '.join(map(str, met))})", flush=True)
    return sorted(out, key=lambda r: r[0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path)
    ap.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=JSON")
    ap.add_argument("--experiments", default="E1,E2")
    ap.add_argument("--trials", type=int, help="trials per experiment (default: the paper's 46 / 40)")
    ap.add_argument("--seed", type=int, default=500_000)
    ap.add_argument("--search-seed", type=int, default=0)
    ap.add_argument("--scale", type=float, default=0.3,
                    help="--optimise: generation 0 within +- this fraction of each (log-)range around the defaults")
    ap.add_argument("--optimise", type=int, default=0, metavar="N",
                    help="N candidates: Latin hypercube then a CMA-like search on E1 with common random numbers")
    ap.add_argument("--generation", type=int, default=24, help="candidates per generation of --optimise")
    ap.add_argument("--validate", type=int, default=5, metavar="K",
                    help="after --optimise: the best K and the defaults on --validation-seed")
    ap.add_argument("--validation-seed", type=int, default=900_000)
    ap.add_argument("--validation-blocks", type=int, default=2)
    ap.add_argument("--resume", action="store_true", help="--optimise: go on from the candidates in --log")
    ap.add_argument("--engine", choices=("compiled", "python"), default="compiled")
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--log", type=Path, help="append every evaluated set as a JSON line")
    ap.add_argument("--studies", type=int, default=1000, metavar="K",
                    help="with at least 4 times the paper's trials: K studies of the paper's size drawn from "
                         "them (0: none)")
    ap.add_argument("--objective", choices=tuple(OBJECTIVES), default="tolerance",
                    help="--optimise: 'tolerance' (E1's medians within 25 %% of the paper's, the default) or "
                         "'studies' (E1's medians and directions against paper-sized studies, the issue's criterion)")
    ap.add_argument("--only", metavar="KEY,KEY,...",
                    help="--optimise: search only these parameters of the search space (the others stay as set)")
    args = ap.parse_args(argv)
    if args.studies < 0:
        ap.error(f"--studies: a number of studies, 0 or more (got {args.studies})")
    cfg = load_config(args.config, _parse_set(args.set) or None)
    global ENGINE, SPACE, OBJECTIVE
    OBJECTIVE = OBJECTIVES[args.objective]
    if args.only:
        keys = [k.strip() for k in args.only.split(",") if k.strip()]
        unknown = sorted(set(keys) - {k for k, *_ in SPACE})
        if unknown:
            ap.error(f"--only: not in the search space: {', '.join(unknown)} (see SPACE in this script)")
        SPACE = tuple(sp for sp in SPACE if sp[0] in keys)
    ENGINE = args.engine
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        if args.optimise:
            ranked = optimise(cfg, args, pool)
            base = {k: getattr(cfg.guppy, k) for k, *_ in SPACE}
            top = [base] + [p for _, p in ranked if p != base][:args.validate]
            checked = validate(cfg, top, args, pool)
            for sc, params, parts in checked:
                tag = " (the defaults)" if params == base else ""
                print(f"validation {sc:.1f}{tag}: {json.dumps(params)}")
            return 0
        results = {}
        for ex in args.experiments.split(","):
            n = args.trials or paper.TRIALS[ex]
            results[ex] = simulate(cfg, paper.CONTROL[ex], n, args.seed + (0 if ex == "E1" else 10_000), pool)
    print(f"{', '.join(f'{ex}: {len(v)} trials' for ex, v in results.items())}, fresh seeds from {args.seed}, "
          f"{time.perf_counter() - t0:.0f} s")
    print(table(results))
    big = {ex: v for ex, v in results.items() if len(v) >= 4 * paper.TRIALS[ex]}
    if args.studies > 0 and big:
        print()
        print(studies_table(big, args.studies, args.seed))
    if "E1" in results:
        obj, parts = objective(results["E1"])
        worst = sorted(parts.items(), key=lambda kv: -kv[1])[:6]
        met = sum(1 for e in parts.values() if e <= 1.0)
        print(f"on E1: search score {score(parts):.1f} ({met} of {len(parts)} terms within their target), "
              f"squared sum {obj:.2f}; largest terms: " + ", ".join(f"{k} {v:.2f}" for k, v in worst))
        if len(results["E1"]) >= 4 * paper.TRIALS["E1"]:
            obj, parts = objective_studies(results["E1"])
            worst = sorted(parts.items(), key=lambda kv: -kv[1])[:6]
            print(f"on E1 against paper-sized studies (--objective studies): score {score(parts):.1f}, squared sum "
                  f"{obj:.2f}; largest terms: " + ", ".join(f"{k} {v:.2f}" for k, v in worst))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
