"""`tankside stats FILES... --against FILES...`: docs/method.md §8 statistics between two treatments.

Each file is analysed (the same summary as `tankside analyze`); then, per summary key, a two-sided
Mann-Whitney U test with medians [min max], N1/N2 and CLES; Student's t per approach index of the follow
time after each approach; and, if given, an unpaired t-test of the body sizes.
"""

from __future__ import annotations

import argparse
import json
import sys

from controller.commands.options import add_config_option
from controller.config import load_config
from controller.errors import UsageError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stats", help="statistics between two treatments (docs/method.md §8): Mann-Whitney U, CLES, t-tests")
    p.add_argument("files", nargs="+", metavar="FILE", help="track files of treatment 1 (e.g. competent)")
    p.add_argument("--against", nargs="+", metavar="FILE", required=True, help="track files of treatment 2")
    p.add_argument("--names", default="1,2", metavar="A,B", help="names of the two treatments (default 1,2)")
    p.add_argument("--body-sizes", metavar="MM,...", help="standard lengths (mm) of treatment 1's fish")
    p.add_argument("--against-body-sizes", metavar="MM,...", help="standard lengths (mm) of treatment 2's fish")
    p.add_argument("--max-index", type=int, default=15, metavar="K",
                   help="t-tests for the first K approach indices (default 15)")
    p.add_argument("--json", action="store_true", help="print the results as one JSON object")
    add_config_option(p)
    p.set_defaults(func=run)


def _sizes(text: str | None, option: str) -> list[float] | None:
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise UsageError(f"{option} must be numbers separated by commas, got {text!r}") from None
    if len(values) < 2:
        raise UsageError(f"{option} needs at least 2 values for a t-test")
    return values


def _summaries(files: list[str], cfg) -> tuple[list[dict], list[str]]:
    from controller.analysis.summary import summarise
    from controller.tracks import TrackError, read_track

    out, bad = [], []
    for name in files:
        try:
            out.append(summarise(read_track(name), cfg))
        except TrackError as err:
            bad.append(str(err))
    return out, bad


def run(args: argparse.Namespace) -> int:
    from controller.analysis.stats import (
        compare_treatments,
        format_mann_whitney,
        format_t,
        t_per_approach_index,
        unpaired_t,
    )

    names = tuple(n.strip() for n in args.names.split(","))
    if len(names) != 2 or not all(names):
        raise UsageError(f"--names must be two names separated by a comma, got {args.names!r}")
    if args.max_index < 1:
        raise UsageError("--max-index must be at least 1")
    sizes_1 = _sizes(args.body_sizes, "--body-sizes")
    sizes_2 = _sizes(args.against_body_sizes, "--against-body-sizes")
    if (sizes_1 is None) != (sizes_2 is None):
        raise UsageError("give --body-sizes and --against-body-sizes together")
    cfg = load_config(args.config)
    s1, bad1 = _summaries(args.files, cfg)
    s2, bad2 = _summaries(args.against, cfg)
    bad = bad1 + bad2
    if bad:
        for msg in bad[:-1]:
            print(f"tankside stats: {msg}", file=sys.stderr)
        raise UsageError(bad[-1])

    comparison = compare_treatments(s1, s2)
    per_index = t_per_approach_index([s.get("follow_by_approach_s") or [] for s in s1],
                                     [s.get("follow_by_approach_s") or [] for s in s2], args.max_index)
    body = unpaired_t(sizes_1, sizes_2) if sizes_1 is not None else None
    if args.json:
        json.dump({"names": list(names), "N1": len(s1), "N2": len(s2), "comparison": comparison,
                   "follow_by_approach_t": per_index, "body_sizes_t": body}, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    print(f"{names[0]}: {len(s1)} trials, {names[1]}: {len(s2)} trials (two-sided Mann-Whitney U; "
          f"CLES = P({names[0]} > {names[1]}) + 0.5 P(=))")
    for key, r in comparison.items():
        print(f"  {key:<26} {format_mann_whitney(r, names) if r else 'no values'}")
    print("follow time after the k-th approach (s), Student t:")
    for row in per_index:
        m1 = "-" if row["mean_1"] is None else f"{row['mean_1']:.1f}"
        m2 = "-" if row["mean_2"] is None else f"{row['mean_2']:.1f}"
        t = "-" if row["t"] is None else f"t={row['t']:.2f}, P={row['P']:.3g}"
        print(f"  k={row['index']:<3} {names[0]} {m1} (N={row['N1']}), {names[1]} {m2} (N={row['N2']}): {t}")
    if body is not None:
        print(f"body sizes (mm): {names[0]} mean {body['mean_1']:.1f}, {names[1]} mean {body['mean_2']:.1f}, "
              f"unpaired {format_t(body)}")
    return 0
