"""`tankside insilico`: an in-silico experiment, competent mode against a control mode."""

from __future__ import annotations

import argparse
import sys

from controller.analysis.stats import format_mann_whitney
from controller.commands.options import (add_config_option, add_duration_option, add_leader_option, check_control, check_duration,
                            load_trial_config)
from controller.commands import print_json
from controller.errors import UsageError
from controller.insilico import run_experiment
from controller.modes import Mode
from controller.sweeps import SweepError, add_sweep_options, check_sweep_options, sweep_client

SHOWN = ("follow_mean_s", "follow_total_s", "approach_count", "avoidance_mean", "carefulness_mean")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("insilico", help="run many simulated trials, competent vs a control mode, with statistics")
    p.add_argument("--control", default=None, metavar="MODE",
                   help="the control mode (experiment 1: fixed, 2: random, 3: inverse; default fixed) or any "
                        "leader's name (docs/leaders.md)")
    add_leader_option(p)
    p.add_argument("--trials", type=int, default=20, metavar="N", help="number of trials, alternating (default 20)")
    p.add_argument("--seed", type=int, default=0, help="trial i simulates the fish of seed SEED + i")
    add_duration_option(p)
    p.add_argument("--out-dir", metavar="DIR", help="keep every trial's track file in DIR")
    p.add_argument("--json", action="store_true", help="print trials and comparison as one JSON object")
    add_sweep_options(p)
    add_config_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    check_control(args)
    if not 2 <= args.trials <= 100_000:
        raise UsageError(f"--trials must be between 2 and 100000, got {args.trials}")
    check_duration(args)
    check_sweep_options(args)
    cfg = load_trial_config(args)
    progress = not args.no_progress and sys.stderr.isatty()
    try:
        with sweep_client(args.workers, args.scheduler) as client:
            result = run_experiment(cfg, args.control, args.trials, seed=args.seed, out_dir=args.out_dir,
                                    chunk=args.chunk, progress=progress, client=client, workers=1,
                                    engine=args.engine)
    except SweepError as err:
        raise UsageError(str(err)) from None
    if args.json:
        print_json(result)
        return 0
    print(f"in-silico experiment: competent vs {args.control}, {args.trials} trials")
    for key in SHOWN:
        r = result["comparison"].get(key)
        line = format_mann_whitney(r, (Mode.COMPETENT, args.control)) if r else "no values"
        print(f"  {key:<20} {line}")
    return 0
