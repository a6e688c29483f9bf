"""/api/trials/{id}/video: a camera trial's video (with HTTP range requests) and its index on the track
file's clock (docs/video.md; the files: controller/video/files.py)."""

from __future__ import annotations

from controller.statuses import TrialStatus
from pathlib import Path
from typing import Any

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from controller.video.files import VideoBroken, VideoFiles, VideoMissing, read_index
from server.deps import AuthDep, SessionDep
from server.errors import Conflict, NotFound
from server.ids import TrialId
from server.retrack_jobs import RetrackState, job_paths
from server.routes.trials import get_trial_or_404

router = APIRouter(prefix="/api/trials", tags=["trials"], dependencies=[AuthDep])

MEDIA_TYPES = {".mp4": "video/mp4", ".webm": "video/webm"}


def video_files(request: Request, session, trial_id: int) -> VideoFiles:
    """The ended trial's video files; 404 when it has none, 409 while it runs."""
    trial = get_trial_or_404(session, trial_id)
    if trial.status == TrialStatus.RUNNING:
        raise Conflict(f"trial {trial_id} is running; its video can be played when it has ended")
    if trial.track_file is None:
        raise NotFound(f"trial {trial_id} has no video: it has not run (status {trial.status})")
    files = VideoFiles(Path(request.app.state.settings.data_dir) / trial.track_file)
    if not files.meta.is_file():
        raise NotFound(f"trial {trial_id} has no video: its tank was not tracked from a camera, or its "
                       "record_video was off")
    return files


def cm_to_px(corners_px) -> list[float] | None:
    """The homography world cm -> camera px (3 x 3, row-major) of the recorded corners, for the panel's
    overlay of the corners and the tracked poses on the video (docs/tracking.md, the calibration)."""
    if not corners_px:
        return None
    from controller.tracking.calibration import Calibration

    cal = Calibration([tuple(c) for c in corners_px])
    return [float(v) for v in cal.Hinv.ravel()]


@router.get("/{trial_id}/video", response_class=FileResponse,
            responses={200: {"content": {"video/mp4": {}, "video/webm": {}}, "description": "the trial's video"},
                       206: {"description": "the requested byte range of the video"}})
async def trial_video(trial_id: TrialId, request: Request, session: SessionDep):
    """The trial's camera video (h264 in fragmented MP4, or vp9 in WebM); Range requests give parts of it
    (a browser seeks with them). 404 when the trial has none, 409 when its file is missing or broken."""
    files = video_files(request, session, trial_id)
    path = files.video
    if path is None:
        raise Conflict(f"the video file of trial {trial_id} is missing from the data folder (its track is "
                       "still served: GET /api/trials/{id}/track)")
    if path.stat().st_size == 0:
        raise Conflict(f"the video file of trial {trial_id} is empty (its track is still served)")
    return FileResponse(path, media_type=MEDIA_TYPES.get(path.suffix, "application/octet-stream"),
                        filename=path.name, content_disposition_type="inline")


@router.get("/{trial_id}/video/index")
async def trial_video_index(trial_id: TrialId, request: Request, session: SessionDep):
    """``{"fps", "frames", "dropped", "t_s": [...]}``: frame i was taken at ``t_s[i]`` on the track file's
    clock (the seconds of the track's frames and of /trace). 404 without a video, 409 when it is broken."""
    files = video_files(request, session, trial_id)

    def read():
        try:
            out = read_index(files.track).as_json()
            out["cm_to_px"] = cm_to_px(out.get("corners_px"))
            return out
        except VideoMissing as err:
            raise NotFound(f"trial {trial_id}: {err}") from None
        except VideoBroken as err:
            raise Conflict(f"the video of trial {trial_id} cannot be read: {err} (its track is still served)") from None

    return {"trial_id": trial_id, **await run_in_threadpool(read)}


class RetrackRequest(BaseModel):
    """Tracking settings for a re-track: the keys of the configuration's [tracking] section (docs/tracking.md);
    those left out are the trial's own."""

    model_config = ConfigDict(extra="forbid")
    tracking: dict[str, Any] = Field(default_factory=dict, description="tracking settings to change, e.g. "
                                     '{"threshold": 30}; the rest are the trial\'s own')


def _retracks(request: Request):
    return request.app.state.retracks


def _describe_job(job: dict) -> str:
    done, total = job.get("frames_done") or 0, job.get("frames_total")
    return f"job {job['job_id']}, {done} of {'?' if total is None else total} frames"


@router.post("/{trial_id}/retrack", status_code=202)
async def start_retrack(trial_id: TrialId, request: Request, session: SessionDep,
                        body: RetrackRequest | None = None):
    """Track the ended trial's video again in the background (its own tracking settings, changed by
    ``tracking``); 202 with the job. The result is a second track file beside the trial's own (GET
    .../retracks). 404 without a video, 409 while the trial or a re-track of it runs, or when the video
    cannot be read; 422 for a tracking setting that is not one."""
    files = video_files(request, session, trial_id)
    jobs = _retracks(request)
    if (job := jobs.running(trial_id)) is not None:
        raise Conflict(f"a re-track of trial {trial_id} is running ({_describe_job(job)}); wait for it to end")
    tracking = (body.tracking if body else {}) or {}

    def prepare():
        from controller.config import ConfigError, config_from_dict, dump_config
        from controller.tracks import TrackError, read_track
        from controller.video.retrack import trial_config

        try:
            read_index(files.track)
        except VideoMissing as err:
            raise NotFound(f"trial {trial_id}: {err}") from None
        except VideoBroken as err:
            raise Conflict(f"the video of trial {trial_id} cannot be read: {err}") from None
        if files.video is None:
            raise Conflict(f"the video file of trial {trial_id} is missing from the data folder")
        try:
            own = trial_config(read_track(files.track))
        except (TrackError, OSError) as err:
            raise Conflict(f"the track of trial {trial_id} cannot be read: {err}") from None
        if not tracking:
            return own
        import tomllib

        data = tomllib.loads(dump_config(own))
        data["tracking"] = {**data.get("tracking", {}), **tracking}
        try:
            return config_from_dict(data)
        except ConfigError as err:
            return str(err).replace("bad configuration: ", "")

    cfg = await run_in_threadpool(prepare)
    if isinstance(cfg, str):
        detail = f"tracking settings: {cfg}"
        return JSONResponse({"detail": detail, "errors": [{"field": "tracking", "reason": cfg}]}, status_code=422)
    try:
        return jobs.start(trial_id, files.track, cfg, tracking)
    except RuntimeError:
        raise Conflict(f"a re-track of trial {trial_id} is running; wait for it to end") from None


def _track_of(request: Request, session, trial_id: int) -> Path:
    trial = get_trial_or_404(session, trial_id)
    if trial.track_file is None:
        raise NotFound(f"trial {trial_id} has no track (status {trial.status}): nothing was re-tracked")
    return Path(request.app.state.settings.data_dir) / trial.track_file


@router.get("/{trial_id}/retracks")
async def list_retracks(trial_id: TrialId, request: Request, session: SessionDep):
    """The trial's re-tracks, the oldest first: ``state`` (tracking, done, failed), ``frames_done`` of
    ``frames_total``, ``settings``, ``result`` (frames, frames_lost, fish_distance_median_cm: the median
    distance of the fish to the live track) or ``error``."""
    track = _track_of(request, session, trial_id)
    return {"trial_id": trial_id, "retracks": await run_in_threadpool(_retracks(request).list, trial_id, track)}


@router.get("/{trial_id}/retracks/{job_id}/trace")
async def retrack_trace(trial_id: TrialId, job_id: int, request: Request, session: SessionDep):
    """The re-tracked poses as GET .../trace gives the live track's (same clock, same samples)."""
    from controller.tracks import TrackError
    from server.tank.track_reading import trace_from_track

    out, _ = job_paths(_track_of(request, session, trial_id), job_id)
    jobs = {j["job_id"]: j for j in _retracks(request).list(trial_id, _track_of(request, session, trial_id))}
    job = jobs.get(job_id)
    if job is None:
        raise NotFound(f"trial {trial_id} has no re-track {job_id} (GET /api/trials/{trial_id}/retracks lists them)")
    if job["state"] != RetrackState.DONE or not out.is_file():
        raise Conflict(f"re-track {job_id} of trial {trial_id} is {job['state']}: no track to draw"
                       + (f" ({job['error']})" if job.get("error") else ""))
    try:
        return {"trial_id": trial_id, "job_id": job_id, **await run_in_threadpool(trace_from_track, out)}
    except (TrackError, OSError) as err:
        raise Conflict(f"re-track {job_id} of trial {trial_id} cannot be read: {err}") from None


@router.get("/{trial_id}/retracks/{job_id}/track", response_class=FileResponse,
            responses={200: {"content": {"application/x-hdf5": {}}, "description": "the re-tracked track file"}})
async def retrack_track(trial_id: TrialId, job_id: int, request: Request, session: SessionDep):
    """The re-tracked track file (robofish HDF5); 404 when there is none."""
    out, _ = job_paths(_track_of(request, session, trial_id), job_id)
    if not out.is_file():
        raise NotFound(f"trial {trial_id} has no finished re-track {job_id}")
    return FileResponse(out, media_type="application/x-hdf5", filename=out.name)
