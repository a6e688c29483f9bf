"""`tankside study`: a planned study in silico (pre-trials, then experiment 1, 2 or 3), with the paper's
results (controller.study; the results object of controller.analysis.results)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from controller.commands.options import (add_config_option, add_duration_option, add_leader_option, check_control, check_duration,
                            load_trial_config)
from controller.commands import print_json
from controller.errors import UsageError
from controller.modes import Mode
from controller.study import EXPERIMENT_CONTROLS, PAPER_FISH, PAPER_PRETRIALS, run_study
from controller.sweeps import SweepError, add_sweep_options, check_sweep_options, sweep_client

# the paper's measures first (docs/method.md §9), then the other comparisons it reports
SHOWN = (("follow_mean_s", "mean follow episode (s)"), ("approach_count", "approaches per trial"),
         ("avoidance_mean", "avoidance score"), ("carefulness_mean", "mean carefulness"),
         ("approach_duration_mean_s", "approach duration (s)"), ("follow_total_s", "following per trial (s)"),
         ("approaches_before_follow", "approaches before following"),
         ("robot_speed_approach_mean", "robot speed in approach (cm/s)"),
         ("fish_speed_approach_mean", "fish speed in approach (cm/s)"))


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="a planned study in silico: pre-trials, then experiment 1, 2 or 3, "
                                     "with the paper's statistics")
    p.add_argument("--experiment", type=int, default=1, metavar="E",
                   help="1: competent vs fixed, 2: vs random, 3: vs inverse (default 1)")
    p.add_argument("--control", default=None, metavar="LEADER",
                   help="compare the competent robot with this leader instead of the experiment's control mode "
                        "(a plug-in's name, docs/leaders.md)")
    add_leader_option(p)
    p.add_argument("--fish", type=int, metavar="N", help="fish in the experiment, modes alternating "
                   "(default: the paper's, 46 for experiment 1, 40 for 2 and 3)")
    p.add_argument("--pretrials", type=int, default=PAPER_PRETRIALS, metavar="M",
                   help=f"competent pre-trial fish for the reference distribution (default {PAPER_PRETRIALS}; "
                        "0: the configured reference)")
    p.add_argument("--seed", type=int, default=0, help="the study's fish are the population's seeds SEED, SEED+1, ...")
    add_duration_option(p)
    p.add_argument("--out-dir", metavar="DIR", help="keep every trial's track file in DIR")
    p.add_argument("--report", metavar="FILE", help="also write the experiment report (as `tankside report`: "
                   "FILE.html with the paper's figures, the figures as SVG and trials.csv beside it)")
    p.add_argument("--json", action="store_true", help="print the study as one JSON object")
    add_sweep_options(p)
    add_config_option(p)
    p.set_defaults(func=run)


def check(args: argparse.Namespace) -> int:
    if args.experiment not in EXPERIMENT_CONTROLS:
        raise UsageError(f"--experiment must be 1 (fixed), 2 (random) or 3 (inverse), got {args.experiment}")
    fish = args.fish if args.fish is not None else PAPER_FISH[args.experiment]
    if not 2 <= fish <= 100_000:
        raise UsageError(f"--fish must be between 2 and 100000 (one fish per treatment at least), got {fish}")
    if not 0 <= args.pretrials <= 100_000:
        raise UsageError(f"--pretrials must be between 0 and 100000, got {args.pretrials}")
    check_duration(args)
    check_sweep_options(args)
    if args.control is not None or args.leader:
        check_control(args)
    if args.report:
        check_report_path(args.report)
    return fish


def run(args: argparse.Namespace) -> int:
    fish = check(args)
    cfg = load_trial_config(args)
    progress = not args.no_progress and sys.stderr.isatty()
    try:
        with sweep_client(args.workers, args.scheduler) as client:
            study = run_study(cfg, args.experiment, fish, pretrials=args.pretrials, seed=args.seed, client=client,
                              chunk=args.chunk, progress=progress, out_dir=args.out_dir,
                              engine=args.engine, control=args.control)
    except SweepError as err:
        raise UsageError(str(err)) from None
    records = study.pop("records")
    text = format_study(study)
    if args.report:
        page = write_study_report(study, records["experiment"], args.report)
        text += f"\nreport: {page}"
    if args.json:
        print_json(study)
    else:
        print(text)
    return 0


def format_study(study: dict) -> str:
    """The study in the paper's words: the reference, every comparison, t per approach index, pooled figures."""
    res = study["results"]
    control = study["control"]
    names = (Mode.COMPETENT, control)
    ref = study["reference"]
    n = res["N"]
    lines = [f"in-silico study, experiment {study['experiment']}: competent vs {control}, "
             f"{study['fish']} fish (N1/N2={n.get('competent', 0)}/{n.get(control, 0)}), seed {study['seed']}"]
    if ref["source"] == "pretrials":
        lines.append(f"pre-trials: {study['pretrials']} competent fish; reference mean carefulness "
                     f"{ref['mean']:.3f} (the fixed value)")
    else:
        lines.append(f"no pre-trials: the configured reference (fixed value {ref['mean']:.3f})")
    lines.append("  reference distribution: " + " ".join(f"{w:.3f}" for w in ref["distribution"]))
    lines.append("comparisons (Mann-Whitney U, two-sided; medians [min max]):")
    for key, label in SHOWN:
        r = res["comparison"].get(key)
        if r is None:
            continue
        lines.append(f"  {label:<32} {r.get('text') or r.get('missing')}")
    rows = [r for r in res.get("follow_by_approach_t", []) if r.get("text")]
    if rows:
        lines.append("following after the k-th approach (Student's t):")
        lines.extend(f"  k={r['index']:<3} {r['text']}" for r in rows)
    bt = res.get("body_size_t") or {}
    if bt.get("text"):
        lines.append(f"body size (mm): {bt['text']}")
    pooled = res.get("pooled") or {}
    if pooled.get("text"):
        lines.append(f"pooled: {pooled['text']}")
    for m in names:
        care = (res.get("carefulness") or {}).get(m) or {}
        if care.get("frequencies"):
            lines.append(f"carefulness values of {m}: mean {care['mean']:.3f}, bins "
                         + " ".join(f"{w:.3f}" for w in care["frequencies"]))
    for lo in res.get("left_out", []):
        lines.append(f"left out: trial {lo['trial_id']} ({lo['status']}): {lo['reason']}")
    return "\n".join(lines)


def check_report_path(path: str) -> Path:
    p = Path(path)
    if p.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"--report needs an .html file name, got {path!r}")
    if not p.parent.is_dir():
        raise UsageError(f"--report: the folder {p.parent} does not exist")
    return p


def write_study_report(study: dict, records: list[dict], path: str) -> Path:
    """The experiment's report by `tankside report`'s code (controller.commands.report.write_report):
    FILE, the figures as SVG and trials.csv in FILE's folder."""
    from controller.commands.report import write_report

    p = check_report_path(path)
    title = (f"In-silico study, experiment {study['experiment']}: competent against {study['control']} "
             f"({study['fish']} fish, seed {study['seed']})")
    page = write_report(p.parent, title, records, [Mode.COMPETENT, study["control"]], study["results"],
                        study["reference"]["distribution"])
    if page != p:
        page.replace(p)
    return p
