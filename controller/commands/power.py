"""`tankside power`: how many fish does a study need? Power over N from replicate studies drawn from a
simulated pool of trials (controller.power)."""

from __future__ import annotations

import argparse
import sys

from controller.commands.options import (add_config_option, add_duration_option, add_leader_option, check_control, check_duration,
                            load_trial_config)
from controller.commands import print_json
from controller.errors import UsageError
from controller.insilico import TrialSpec, run_trials
from controller.modes import Mode
from controller.power import MEASURES, plot_power, power_curve
from controller.sweeps import SweepError, add_sweep_options, check_sweep_options, sweep_client

DEFAULT_NS = "10,20,30,46,60"
DEFAULT_POOL = 200


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("power", help="power of an in-silico study over the number of fish (how many fish for 80 %%)")
    p.add_argument("--control", default=None, metavar="MODE",
                   help="the control mode: fixed (experiment 1), random (2) or inverse (3); default fixed; or "
                        "any leader's name (docs/leaders.md)")
    add_leader_option(p)
    p.add_argument("--n", default=DEFAULT_NS, metavar="N,N,..",
                   help=f"study sizes in fish, both treatments together (default {DEFAULT_NS})")
    p.add_argument("--replicates", type=int, default=500, metavar="R", help="replicate studies per N (default 500)")
    p.add_argument("--pool", type=int, default=DEFAULT_POOL, metavar="P",
                   help=f"simulated trials per treatment to draw the studies from (default {DEFAULT_POOL})")
    p.add_argument("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    p.add_argument("--seed", type=int, default=0, help="pool fish are the population's seeds SEED, SEED+1, ...")
    add_duration_option(p)
    p.add_argument("--plot", metavar="FILE", help="write the power curves with their intervals to FILE (PNG)")
    p.add_argument("--json", action="store_true",
                   help='print {"control", "n", "power": {measure: [..]}, "n_for_80": {measure: n|null}, ..}')
    add_sweep_options(p)
    add_config_option(p)
    p.set_defaults(func=run)


def parse_ns(text: str) -> list[int]:
    ns = []
    for part in text.split(","):
        part = part.strip()
        try:
            n = int(part)
        except ValueError:
            raise UsageError(f"--n takes whole numbers separated by commas, e.g. {DEFAULT_NS}; got {text!r}") from None
        if n < 2:
            raise UsageError(f"--n: every study needs at least 2 fish (one per treatment), got {n}")
        if n > 100_000:
            raise UsageError(f"--n: at most 100000 fish per study, got {n}")
        ns.append(n)
    return sorted(set(ns))


def check(args: argparse.Namespace) -> list[int]:
    check_control(args)
    ns = parse_ns(args.n)
    if not 1 <= args.replicates <= 1_000_000:
        raise UsageError(f"--replicates must be between 1 and 1000000, got {args.replicates}")
    if not 2 <= args.pool <= 100_000:
        raise UsageError(f"--pool must be between 2 and 100000 trials per treatment, got {args.pool}")
    if not 0 < args.alpha < 1:
        raise UsageError(f"--alpha must be between 0 and 1, got {args.alpha:g}")
    check_duration(args)
    if args.plot:
        from pathlib import Path

        if not Path(args.plot).parent.is_dir():
            raise UsageError(f"--plot: the folder {Path(args.plot).parent} does not exist")
    check_sweep_options(args)
    return ns


def pool_specs(control: str, pool: int, seed: int) -> list[TrialSpec]:
    """``pool`` trials per treatment, alternating, every trial a new fish (seed + i)."""
    return [TrialSpec(i, Mode.COMPETENT if i % 2 == 0 else control, seed + i, None) for i in range(2 * pool)]


def run(args: argparse.Namespace) -> int:
    ns = check(args)
    cfg = load_trial_config(args)
    progress = not args.no_progress and sys.stderr.isatty()
    specs = pool_specs(args.control, args.pool, args.seed)
    try:
        with sweep_client(args.workers, args.scheduler) as client:
            trials = run_trials(cfg, specs, client=client, chunk=args.chunk, progress=progress,
                                engine=args.engine)
    except SweepError as err:
        raise UsageError(str(err)) from None
    competent = [s for s in trials if s.get("mode") == Mode.COMPETENT]
    control = [s for s in trials if s.get("mode") == args.control]
    result = power_curve(competent, control, args.control, ns, replicates=args.replicates, alpha=args.alpha,
                         seed=args.seed)
    if args.plot:
        plot_power(result, args.plot)
    if args.json:
        print_json(result)
        return 0
    print(f"power: competent vs {args.control}, {args.replicates} replicate studies per N drawn from "
          f"{len(competent)} / {len(control)} simulated trials; P < {args.alpha:g} in the paper's direction")
    print(f"  {'N':>6}  " + "  ".join(f"{m:>24}" for m in MEASURES))
    for i, n in enumerate(result["n"]):
        cells = []
        for m in MEASURES:
            lo, hi = result["ci95"][m][i]
            cells.append(f"{result['power'][m][i]:>6.2f} [{lo:.2f} {hi:.2f}]".rjust(24))
        print(f"  {n:>6}  " + "  ".join(cells))
    for m in MEASURES:
        n80 = result["n_for_80"][m]
        print(f"  80 % power for {m}: " + (f"N = {n80} fish" if n80 is not None
                                            else f"not reached up to N = {max(result['n'])}"))
    if args.plot:
        print(f"  plot: {args.plot}")
    return 0
