"""`tankside report --experiment ID [--db URL --data DIR] --out DIR`: the report of a stored experiment,
from the service's database and data folder, by the code the results route uses
(server/experiment_results.py). The report itself and the files mode are controller/commands/report.py."""

from __future__ import annotations

import argparse

from controller.commands import report
from controller.errors import UsageError


def run_experiment(args: argparse.Namespace) -> int:
    from sqlmodel import Session

    from controller.analysis.results import check_include
    from controller.config import load_config
    from server import db
    from server.experiment_results import ResultsCache, modes_of
    from server.models import Experiment
    from server.settings import DB_FILE_NAME, Settings, SettingsError

    try:
        env = Settings.from_env().model_dump(exclude_defaults=True)
        settings = Settings.build(**{**env, "db_url": args.db, "data_dir": args.data})
    except SettingsError as err:
        raise UsageError(str(err)) from None
    try:
        include = check_include(args.include.split(","))
    except ValueError as err:
        raise UsageError(f"--{err}") from None
    url = settings.database_url
    if args.db is None and not (settings.data_dir / DB_FILE_NAME).exists():
        raise UsageError(f"no database in {settings.data_dir}: give --data DIR (the service's data folder) or --db URL")
    cfg = load_config(args.config)
    cache = ResultsCache(cfg, settings.data_dir)
    engine = db.make_engine(url)
    try:
        with Session(engine) as s:
            try:
                exp = s.get(Experiment, args.experiment)
            except Exception as err:  # noqa: BLE001 - a database that cannot be read
                raise UsageError(f"cannot read the database: {str(err).splitlines()[0]}") from None
            if exp is None:
                raise UsageError(f"experiment {args.experiment} not found")
            _fp, records, results = cache.get(s, exp, include)
            reference = list(cfg.carefulness.reference_distribution)
            if exp.reference_experiment_id is not None:
                ref = s.get(Experiment, exp.reference_experiment_id)
                if ref is not None:
                    reference = cache.get(s, ref, include)[2].get("reference_distribution") or reference
            return report.finish(args, f"Experiment {exp.id}: {exp.name}", records, modes_of(exp), results, reference)
    finally:
        engine.dispose()


def register(sub: argparse._SubParsersAction) -> None:
    report.register(sub, run_experiment=run_experiment)
