"""/api/replays: track files to replay that are not a trial's (robofish HDF5 from elsewhere), put by the
experimenter into the data folder's ``replays/`` folder. Read only: a file is named by its name in that
folder, nothing else can be read."""

from __future__ import annotations

from datetime import datetime, timezone
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool

from server.deps import AuthDep
from server.errors import Conflict, NotFound
from server.tank.track_reading import trace_from_track

REPLAYS_DIR_NAME = "replays"
TRACK_SUFFIXES = (".hdf5", ".h5")

router = APIRouter(prefix="/api/replays", tags=["replays"], dependencies=[AuthDep])


def replays_dir(request: Request) -> Path:
    return Path(request.app.state.settings.data_dir) / REPLAYS_DIR_NAME


def _files(folder: Path) -> dict[str, Path]:
    if not folder.is_dir():
        return {}
    return {p.name: p for p in sorted(folder.iterdir()) if p.is_file() and p.suffix.lower() in TRACK_SUFFIXES}


@router.get("")
async def list_replays(request: Request):
    """The track files in ``DATA/replays/`` (name, size, last change), by name."""
    folder = replays_dir(request)
    out = []
    for name, p in _files(folder).items():
        st = p.stat()
        out.append({"name": name, "size_bytes": st.st_size,
                    "modified_at": datetime.fromtimestamp(st.st_mtime, timezone.utc).isoformat(timespec="seconds").replace("+00:00", "Z")})
    return {"folder": str(folder), "files": out}


@router.get("/{name}/trace")
async def replay_trace(name: str, request: Request):
    """The file's trace (the fields of GET /api/trials/{id}/trace, at <= 5 Hz) and its events."""
    path = _files(replays_dir(request)).get(name)
    if path is None:
        raise NotFound(f"no track file {name!r} in the replays folder (put robofish .hdf5 files into {REPLAYS_DIR_NAME}/ "
                       "in the data folder)")

    def read():
        from controller.tracks import TrackError, read_track

        try:
            track = read_track(path)
            events = [{"t_s": float(e.t_s), "type": e.type, "text": e.text} for e in track.events]
            return {"name": name, "frequency_hz": track.frequency_hz, "events": events, **trace_from_track(path)}
        except (TrackError, OSError, KeyError, ValueError) as err:
            raise Conflict(f"the track file {name!r} cannot be read: {err}") from None

    return await run_in_threadpool(read)
