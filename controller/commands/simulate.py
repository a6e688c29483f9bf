"""`tankside simulate`: one whole trial in the simulated tank, unpaced, to a track file and a summary."""

from __future__ import annotations

import argparse
from pathlib import Path

from controller.commands.options import (add_config_option, add_duration_option, add_mode_option, check_duration,
                                         check_mode, load_trial_config)
from controller.commands import print_json
from controller.loop import run_unpaced, simulated_trial
from controller.errors import UsageError

MAX_FISH = 50


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "simulate",
        help="run one trial (docs/method.md §2 timeline) in the simulated tank and write its track file",
        description=(
            "Run one complete trial in the simulated tank, faster than real time. With --robot none, "
            "simulate a group of fish without the robot and without the start box."
        ),
    )
    add_mode_option(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the fish population, the robot and the policy")
    add_duration_option(p)
    p.add_argument("--out", metavar="FILE", help="track file to write (default: tankside-MODE-seedN.hdf5)")
    p.add_argument("--json", action="store_true", help="print the per-trial summary as one JSON object")
    p.add_argument("--fish", type=int, default=1, metavar="N", help="number of live fish (default 1)")
    p.add_argument("--robot", choices=("sim", "none"), default="sim", help="'none': fish only, no start box")
    p.add_argument("--camera", action="store_true", help="feed the behaviour with poses tracked on rendered frames")
    p.add_argument("--resolution", type=int, default=1024, metavar="PX", help="camera resolution (default 1024)")
    add_config_option(p)
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    check_duration(args)
    if not (1 <= args.fish <= MAX_FISH):
        raise UsageError(f"--fish must be between 1 and {MAX_FISH}, got {args.fish}")
    if args.camera and not (64 <= args.resolution <= 2040):
        raise UsageError(f"--resolution must be between 64 and 2040 px, got {args.resolution}")
    if args.seed < 0:
        raise UsageError(f"--seed must be a non-negative integer, got {args.seed}")
    check_mode(args)


def run(args: argparse.Namespace) -> int:
    _check(args)
    cfg = load_trial_config(args)
    robot = args.robot == "sim"
    mode = args.mode if robot else None
    out = Path(args.out) if args.out else Path(f"tankside-{mode or 'fish'}-seed{args.seed}.hdf5")
    if out.parent and not out.parent.exists():
        raise UsageError(f"the folder of --out does not exist: {out.parent}")
    trial = simulated_trial(
        cfg, mode, args.seed, out, n_fish=args.fish, robot=robot, camera=args.camera, resolution=args.resolution
    )
    summary = run_unpaced(trial) or {}
    tracking = getattr(trial.world, "accuracy", None)
    if callable(tracking):
        summary["tracking"] = tracking()
    if args.json:
        print_json(summary)
    else:
        print(f"track file: {out}")
        for key, value in summary.items():
            print(f"{key:>28}: {value}")
    return 0
