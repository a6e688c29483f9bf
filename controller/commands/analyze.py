"""`tankside analyze FILE...`: the per-trial metrics of docs/method.md §8 for track files, ours or foreign.

Bad files (missing, truncated, not HDF5, no fish) are reported on stderr, one line each; the good ones
are still analysed, and the exit status is 2 if any file was bad.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from controller.commands.options import add_config_option
from controller.config import load_config

# (summary key, column title, format) of the text table
COLUMNS = [
    ("mode", "mode", "{}"),
    ("duration_s", "duration s", "{:.1f}"),
    ("left_start_box_s", "left box s", "{:.1f}"),
    ("follow_count", "episodes", "{}"),
    ("follow_total_s", "follow total s", "{:.1f}"),
    ("follow_mean_s", "follow mean s", "{:.1f}"),
    ("approach_count", "approaches", "{}"),
    ("approaches_before_follow", "appr. before X", "{}"),
    ("approach_duration_mean_s", "approach s", "{:.1f}"),
    ("avoidance_mean", "avoidance", "{:.3f}"),
    ("carefulness_mean", "carefulness", "{:.3f}"),
    ("robot_speed_approach_mean", "robot cm/s (appr.)", "{:.2f}"),
    ("fish_speed_approach_mean", "fish cm/s (appr.)", "{:.2f}"),
]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("analyze", help="per-trial metrics (docs/method.md §8) of track files, ours or foreign")
    p.add_argument("files", nargs="+", metavar="FILE", help="robofish track files (HDF5)")
    p.add_argument("--json", action="store_true", help="print a JSON list, one summary object per good file")
    add_config_option(p)
    p.set_defaults(func=run)


def _cell(value, fmt: str) -> str:
    if value is None:
        return "-"
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def _short_names(files: list[str]) -> list[str]:
    """The files' base names, or the names as given when two base names collide."""
    base = [Path(f).name for f in files]
    return base if len(set(base)) == len(base) else list(files)


def format_table(summaries: list[dict]) -> str:
    """One row per file, then each file's notes."""
    names = _short_names([s["file"] for s in summaries])
    head = ["file"] + [title for _, title, _ in COLUMNS]
    rows = [[n] + [_cell(s.get(k), f) for k, _, f in COLUMNS] for n, s in zip(names, summaries)]
    widths = [max(len(r[i]) for r in [head] + rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) if i == 0 else c.rjust(w) for i, (c, w) in enumerate(zip(r, widths)))
             for r in [head] + rows]
    if summaries:
        x = summaries[0].get("follow_before_approaches_s")
        lines.append(f"(appr. before X: approaches before {x:g} s of following in total; '-' if never reached)")
    for n, s in zip(names, summaries):
        if s.get("follow_episodes"):
            eps = ", ".join(f"{a:.1f}-{b:.1f}" for a, b in s["follow_episodes"])
            lines.append(f"{n}: follow episodes (s) {eps}")
        for note in s.get("notes", []):
            lines.append(f"{n}: {note}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from controller.analysis.summary import summarise
    from controller.tracks import TrackError, read_track

    cfg = load_config(args.config)
    summaries, bad = [], 0
    for name in args.files:
        try:
            track = read_track(name)
        except TrackError as err:
            print(f"tankside analyze: {err}", file=sys.stderr)
            bad += 1
            continue
        summaries.append({"file": name, **summarise(track, cfg)})
    if args.json:
        json.dump(summaries, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
    elif summaries:
        print(format_table(summaries))
    return 2 if bad else 0
