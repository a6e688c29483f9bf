"""`tankside evaluate FILES... --against FILES...`: compare two sets of tracks (e.g. a fish model with
real guppies) by their distributions and the Wasserstein distance of each (see docs/analysis.md)."""

from __future__ import annotations

import argparse
import json
import sys

from controller.commands.options import add_config_option
from controller.errors import UsageError
from controller.config import load_config


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("evaluate", help="compare two sets of track files: distributions and Wasserstein distances")
    p.add_argument("files", nargs="+", metavar="FILE", help="the tracks to judge (e.g. simulated)")
    p.add_argument("--against", nargs="+", metavar="FILE", required=True,
                   help="the reference tracks (e.g. real recordings such as the RoboFish lab's live-pair tracks)")
    p.add_argument("--plots", metavar="DIR", help="write PNG plots into this folder")
    p.add_argument("--rate", type=float, metavar="HZ",
                   help="compare at this rate (default: the lowest rate of all files)")
    p.add_argument("--json", action="store_true", help="print the comparison as one JSON object")
    add_config_option(p)
    p.set_defaults(func=run)


def _load(files: list[str]):
    from controller.tracks import TrackError, read_track

    tracks, bad = [], []
    for name in files:
        try:
            tracks.append(read_track(name))
        except TrackError as err:
            bad.append(str(err))
    return tracks, bad


def run(args: argparse.Namespace) -> int:
    from controller.analysis.evaluate import evaluate, format_table, write_plots

    cfg = load_config(args.config)
    if args.rate is not None and not (0 < args.rate <= 1000):
        raise UsageError(f"--rate must be in (0, 1000] Hz, got {args.rate:g}")
    a, bad_a = _load(args.files)
    b, bad_b = _load(args.against)
    bad = bad_a + bad_b
    if bad:
        for msg in bad[:-1]:
            print(f"tankside evaluate: {msg}", file=sys.stderr)
        raise UsageError(bad[-1])
    ev = evaluate(a, b, rate_hz=args.rate, default_size_cm=(cfg.tank.width_cm, cfg.tank.height_cm))
    names = ("files", "against")
    plots = write_plots(ev, args.plots, names) if args.plots else []
    if args.json:
        out = ev.as_dict() | {"files": args.files, "against": args.against, "plots": [str(p) for p in plots]}
        json.dump(out, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print(format_table(ev, names))
        if plots:
            print(f"{len(plots)} plots written to {args.plots}")
    return 0
