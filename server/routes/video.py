"""/api/trials/{id}/video: a camera trial's video (with HTTP range requests) and its index on the track
file's clock (docs/video.md; the files: controller/video/files.py)."""

from __future__ import annotations

from controller.statuses import TrialStatus
from pathlib import Path

from fastapi import APIRouter, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse

from controller.video.files import VideoBroken, VideoFiles, VideoMissing, read_index
from server.deps import AuthDep, SessionDep
from server.errors import Conflict, NotFound
from server.ids import TrialId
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
