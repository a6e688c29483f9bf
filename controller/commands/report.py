"""`tankside report`: an experiment's results as one self-contained HTML file plus the figures as files.

    tankside report FILES... --against FILES... --names A,B --out DIR     (track files, this module)
    tankside report --experiment ID [--db URL --data DIR] --out DIR       (stored trials: server/report_cli.py)

Both write DIR/report.html (figures embedded as SVG, no network), DIR/<figure>.svg and DIR/trials.csv;
``--json`` prints the results object (the one GET /api/experiments/{id}/results gives) instead of the
summary line. The results are computed by controller.analysis.results, the code `tankside stats` and the
service use.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from controller.analysis.trial_record import TrialRecord
from controller.commands.options import add_config_option
from controller.errors import UsageError
from controller.statuses import TrialStatus


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("files", nargs="*", metavar="FILE", help="track files of the first group (e.g. competent)")
    p.add_argument("--against", nargs="+", metavar="FILE", help="track files of the second group")
    p.add_argument("--names", default="competent,control", metavar="A,B",
                   help="names of the two groups (default competent,control)")
    p.add_argument("--experiment", type=int, metavar="ID", help="a stored experiment instead of files")
    p.add_argument("--include", default="completed,stopped", metavar="STATUSES",
                   help="with --experiment: statuses to analyse (default completed,stopped; also interrupted)")
    p.add_argument("--db", metavar="URL", help="with --experiment: the service's database URL (default: in --data)")
    p.add_argument("--data", metavar="DIR", help="with --experiment: the service's data folder (default ./tankside-data)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write report.html and the figures to")
    p.add_argument("--json", action="store_true", help="print the results object as JSON")
    add_config_option(p)


def names_of(text: str) -> tuple[str, str]:
    names = tuple(n.strip() for n in text.split(","))
    if len(names) != 2 or not all(names) or names[0] == names[1]:
        raise UsageError(f"--names must be two different names separated by a comma, got {text!r}")
    return names  # type: ignore[return-value]


def records_from_files(files: list[str], mode: str, cfg, first_id: int) -> list[TrialRecord]:
    """Trial records (controller/analysis/trial_record.py) of track files; a bad file is a UsageError naming it."""
    from controller.analysis.series import trial_series
    from controller.analysis.summary import summarise
    from controller.tracks import TrackError, read_track

    out = []
    for i, name in enumerate(files):
        try:
            track = read_track(name)
            summary = summarise(track, cfg)
            series = trial_series(track, cfg, summary)
        except TrackError as err:
            raise UsageError(str(err)) from None
        except Exception as err:  # noqa: BLE001 - a file that reads but cannot be analysed
            raise UsageError(f"{name}: cannot be analysed: {err}") from None
        out.append(TrialRecord(trial_id=first_id + i, fish_tag=Path(name).stem, body_size_mm=None, mode=mode,
                               status=TrialStatus.COMPLETED, summary=summary, series=series, problem=None, file=name))
    return out


def write_report(out: Path, title: str, records: list[dict], modes: list[str], results: dict,
                 reference) -> Path:
    """DIR/report.html, DIR/<figure>.svg and DIR/trials.csv; returns the HTML file's path."""
    from controller.analysis.export import report_html, trials_csv
    from controller.analysis.figures import FIGURES, render, used_records

    out.mkdir(parents=True, exist_ok=True)
    used = used_records(records, results)
    figures = {n: render(n, used, modes, results, reference) for n in FIGURES}
    for n, svg in figures.items():
        (out / f"{n}.svg").write_bytes(svg)
    (out / "trials.csv").write_text(trials_csv(results), encoding="utf-8")
    page = out / "report.html"
    page.write_text(report_html(results, figures, title), encoding="utf-8")
    return page


def finish(args: argparse.Namespace, title: str, records: list[dict], modes: list[str], results: dict,
           reference) -> int:
    from controller.analysis.export import comparison_rows

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"--out must be a folder, {out} is a file")
    page = write_report(out, title, records, modes, results, reference)
    if args.json:
        json.dump(results, sys.stdout, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    print(f"report: {page}")
    for key, text in comparison_rows(results)[:4]:
        print(f"  {key:<26} {text}")
    return 0


def run_files(args: argparse.Namespace) -> int:
    from controller.analysis.results import experiment_results
    from controller.config import load_config

    if not args.files or not args.against:
        raise UsageError("give track files and --against track files, or --experiment ID")
    names = names_of(args.names)
    cfg = load_config(args.config)
    records = records_from_files(args.files, names[0], cfg, 1)
    records += records_from_files(args.against, names[1], cfg, len(records) + 1)
    results = experiment_results(records, list(names))
    return finish(args, f"{names[0]} against {names[1]}", records, list(names), results,
                  cfg.carefulness.reference_distribution)


def register(sub: argparse._SubParsersAction, run_experiment=None) -> None:
    """The `report` sub-command; ``run_experiment(args)`` handles --experiment (the service's side)."""
    p = sub.add_parser("report", help="an experiment's results as one self-contained HTML report with the paper's figures",
                       description=__doc__.split("\n\n")[0])
    add_arguments(p)

    def run(args: argparse.Namespace) -> int:
        if args.experiment is not None:
            if args.files or args.against:
                raise UsageError("give either --experiment ID or track files with --against, not both")
            if run_experiment is None:
                raise UsageError("--experiment needs the service's database (install the server part)")
            return run_experiment(args)
        return run_files(args)

    p.set_defaults(func=run)
