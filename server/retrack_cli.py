"""`tankside retrack --data DIR --trial ID --out FILE [--config FILE]`: track a stored trial's video again
(controller/video/retrack.py) with the tank's recorded corners and background and the given tracking
settings (default: the trial's own), into a robofish track file. The trial is looked up in the
service's database (``--db URL`` or the data folder's SQLite file). docs/video.md, "Re-tracking"."""

from __future__ import annotations

from controller.statuses import TrialStatus
import argparse
import sys
import time
from pathlib import Path

from controller.commands.options import add_config_option
from controller.errors import UsageError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("retrack", help="track a stored trial's video again into a new track file",
                       description="Track the recorded video of a trial of the service's data folder again "
                                   "(its tank's corners and background, the tracking settings of --config or "
                                   "the trial's own) into a robofish track file.")
    p.add_argument("--data", required=True, metavar="DIR", help="the service's data folder")
    p.add_argument("--db", metavar="URL", help="the service's database (default: the data folder's SQLite file)")
    p.add_argument("--trial", required=True, type=int, metavar="ID", help="the trial's id")
    p.add_argument("--out", required=True, metavar="FILE", help="the track file to write (.hdf5)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    add_config_option(p)
    p.set_defaults(func=run)


def track_file_of(data: Path, db_url: str | None, trial_id: int) -> Path:
    """The trial's track file in the data folder (UsageError: no database, unknown trial, no track)."""
    from sqlmodel import Session

    from server import db
    from server.models import Trial
    from server.settings import DB_FILE_NAME, Settings, SettingsError

    try:
        settings = Settings.build(db_url=db_url, data_dir=data)
    except SettingsError as err:
        raise UsageError(str(err)) from None
    if db_url is None and not (settings.data_dir / DB_FILE_NAME).exists():
        raise UsageError(f"no database in {settings.data_dir}: give --data DIR (the service's data folder) or --db URL")
    engine = db.make_engine(settings.database_url)
    try:
        with Session(engine) as s:
            try:
                trial = s.get(Trial, trial_id)
            except Exception as err:  # noqa: BLE001 - a database that cannot be read
                raise UsageError(f"cannot read the database: {str(err).splitlines()[0]}") from None
            if trial is None:
                raise UsageError(f"trial {trial_id} not found")
            if trial.status == TrialStatus.RUNNING:
                raise UsageError(f"trial {trial_id} is running; re-track it when it has ended")
            if trial.track_file is None:
                raise UsageError(f"trial {trial_id} has no video: it has not run (status {trial.status})")
            return settings.data_dir / trial.track_file
    finally:
        engine.dispose()


def run(args: argparse.Namespace) -> int:
    from controller.config import load_config
    from controller.video.files import VideoBroken, VideoMissing, read_index
    from controller.video.retrack import retrack

    track = track_file_of(Path(args.data), args.db, args.trial)
    try:
        read_index(track)  # the video is there and readable, before the progress bar starts
    except VideoMissing as err:
        raise UsageError(f"trial {args.trial}: {err}") from None
    except VideoBroken as err:
        raise UsageError(f"the video of trial {args.trial} cannot be read: {err}") from None
    out = Path(args.out)
    if not out.parent.exists():
        raise UsageError(f"the folder of --out does not exist: {out.parent}")
    if out.resolve() == track.resolve():
        raise UsageError("--out is the trial's own track file; choose another file")
    cfg = load_config(args.config) if args.config else None
    bar = None
    if not args.quiet:
        from tqdm import tqdm

        bar = tqdm(total=0, unit="frame", desc=f"re-tracking trial {args.trial}", file=sys.stderr)

    def progress(done: int, total: int) -> None:
        if bar is not None:
            bar.total = total
            bar.update(done - bar.n)

    t0 = time.monotonic()
    try:
        result = retrack(track, out, cfg, progress=progress)
    except VideoMissing as err:
        raise UsageError(f"trial {args.trial}: {err}") from None
    except VideoBroken as err:
        raise UsageError(f"the video of trial {args.trial} cannot be read: {err}") from None
    finally:
        if bar is not None:
            bar.close()
    d = result["fish_distance_median_cm"]
    print(f"re-tracked {result['frames']} frames of trial {args.trial} in {time.monotonic() - t0:.1f} s -> {out}: "
          f"{result['frames_lost']} lost, {result['dropped']} dropped by the recorder; fish vs the live track: "
          f"median {'-' if d is None else f'{d:.3f}'} cm", file=sys.stderr)
    return 0
