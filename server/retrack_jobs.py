"""Re-tracks of finished trials started from the service (POST /api/trials/{id}/retrack, docs/video.md,
"Re-tracking from the panel").

A job runs controller/video/retrack.py in a process of its own (spawned, niced: the decoding and the
tracker take a core for seconds to minutes and must not hold up the event loop nor a running trial's
step); a reader thread takes its progress from a pipe. Its result is a second track file beside the
trial's own, never replacing it, with a small description of the job:

    trial-00007-competent.hdf5              the live track (untouched)
    trial-00007-competent.retrack-1.hdf5    the first re-track
    trial-00007-competent.retrack-1.json    its job: state, frames done / total, settings, result or error

The descriptions on disk are the list of re-tracks (GET /api/trials/{id}/retracks), so finished jobs
outlive the service; one a service left unfinished reads as failed ("the service stopped ...").
"""

from __future__ import annotations

import json
import multiprocessing
import os
import re
import threading
import time
from datetime import datetime, timezone
from enum import StrEnum
from pathlib import Path


class RetrackState(StrEnum):
    """Where a re-track job is."""

    TRACKING = "tracking"
    DONE = "done"
    FAILED = "failed"


JOB_SUFFIX = re.compile(r"\.retrack-(\d+)\.json$")
PROGRESS_EVERY_S = 0.25


def job_paths(track: Path, job_id: int) -> tuple[Path, Path]:
    """The re-track's track file and its description, beside the trial's track ``track``."""
    base = f"{track.stem}.retrack-{int(job_id)}"
    return track.with_name(base + ".hdf5"), track.with_name(base + ".json")


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def _write(path: Path, job: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(job, indent=1))
    os.replace(tmp, path)


def _child(track: str, out: str, cfg, conn) -> None:
    """The job's process: track the video again, send ("progress", done, total), then ("done", result)
    or ("failed", message)."""
    try:
        os.nice(10)
    except OSError:
        pass
    from controller.video.files import VideoBroken, VideoMissing
    from controller.video.retrack import retrack

    last = [0.0]

    def progress(done: int, total: int) -> None:
        now = time.monotonic()
        if now - last[0] >= PROGRESS_EVERY_S or done == total:
            last[0] = now
            conn.send(("progress", done, total))

    try:
        conn.send(("done", retrack(track, out, cfg, progress=progress)))
    except (VideoMissing, VideoBroken) as err:
        conn.send(("failed", f"the video cannot be tracked again: {err}"))
    except Exception as err:  # noqa: BLE001 - said in the job's description, not lost in a log
        conn.send(("failed", f"{type(err).__name__}: {err}"))
    finally:
        conn.close()


class RetrackJobs:
    """The service's re-track jobs: at most one at a time per trial (``running(trial_id)``)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._live: dict[int, dict] = {}  # trial id -> the running job's description

    def running(self, trial_id: int) -> dict | None:
        with self._lock:
            job = self._live.get(trial_id)
            return dict(job) if job else None

    def list(self, trial_id: int, track: Path) -> list[dict]:
        """Every re-track of the trial, the oldest first (the running one with its progress)."""
        out = []
        for p in sorted(track.parent.glob(f"{track.stem}.retrack-*.json"),
                        key=lambda p: int(JOB_SUFFIX.search(p.name).group(1)) if JOB_SUFFIX.search(p.name) else 0):
            try:
                job = json.loads(p.read_text())
            except (OSError, ValueError):
                continue
            out.append(job)
        live = self.running(trial_id)
        for k, job in enumerate(out):
            if live and job.get("job_id") == live["job_id"]:
                out[k] = live
            elif job.get("state") == RetrackState.TRACKING:
                job.update(state=RetrackState.FAILED, error="the service stopped before the re-track ended")
        return out

    def start(self, trial_id: int, track: Path, cfg, settings: dict | None) -> dict:
        """Start a re-track of ``track`` (the caller checked the trial and its video); returns the job."""
        with self._lock:
            if trial_id in self._live:
                raise RuntimeError("a re-track is running")
            ids = [int(m.group(1)) for p in track.parent.glob(f"{track.stem}.retrack-*.json")
                   if (m := JOB_SUFFIX.search(p.name))]
            job_id = max(ids, default=0) + 1
            out, desc = job_paths(track, job_id)
            assert out != track and desc != track
            job = {"job_id": job_id, "trial_id": trial_id, "state": RetrackState.TRACKING, "frames_done": 0,
                   "frames_total": None, "settings": settings or {}, "track_file": out.name,
                   "started_at": _now(), "ended_at": None, "result": None, "error": None}
            _write(desc, job)
            self._live[trial_id] = job
        ctx = multiprocessing.get_context("spawn")
        parent, child = ctx.Pipe(duplex=False)
        proc = ctx.Process(target=_child, args=(str(track), str(out), cfg, child), daemon=True,
                           name=f"tankside-retrack-{trial_id}-{job_id}")
        proc.start()
        child.close()
        threading.Thread(target=self._follow, args=(trial_id, proc, parent, desc, track), daemon=True,
                         name=f"retrack-reader-{trial_id}").start()
        return dict(job)

    def _follow(self, trial_id: int, proc, conn, desc: Path, track_file: Path) -> None:
        end: tuple = ("failed", "the re-track process ended without a result")
        try:
            while True:
                try:
                    msg = conn.recv()
                except (EOFError, OSError):
                    break
                if msg[0] == "progress":
                    with self._lock:
                        self._live[trial_id].update(frames_done=msg[1], frames_total=msg[2])
                else:
                    end = msg
                    break
        finally:
            proc.join(timeout=30)
            with self._lock:  # described on disk before the slot is free: no moment without either
                job = self._live[trial_id]
                job["ended_at"] = _now()
                if end[0] == "done":
                    job.update(state=RetrackState.DONE, result=end[1], frames_done=end[1]["frames"])
                else:
                    job.update(state=RetrackState.FAILED, error=end[1])
                    out = desc.with_name(desc.name[: -len(".json")] + ".hdf5")
                    if out != track_file:  # never the live track
                        out.unlink(missing_ok=True)
                _write(desc, job)
                del self._live[trial_id]
