"""/api/tanks: the tanks of the service, their emergency stop, camera picture and calibration.

Records (server/tank/models.py) and their services (server/tank/registry.py). A set-up that cannot work
(corners that are not four, not convex or not clockwise; a real tank without a camera ...) is a 422
naming the field and the reason; an existing name 409; changing a tank while it runs a trial 409.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import APIRouter, FastAPI, Request, Response
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse

from server.deps import AuthDep
from server.errors import Conflict, NotFound
from server.tank.models import TankCreate, TankPublic, TankSetupError, TankUpdate
from server.tank.paths import BACKGROUNDS_DIR, served_background
from server.tank.setup import CameraUnavailable, jpeg, png, snapshot, take_background

router = APIRouter(prefix="/api/tanks", tags=["tanks"], dependencies=[AuthDep])



def _tanks(request: Request):
    return request.app.state.tanks


@router.get("", response_model=list[TankPublic])
async def list_tanks(request: Request):
    """Every tank with its state at a glance (``live``: state, trial, trial clock, prompts waiting)."""
    return _tanks(request).all_public()


@router.post("", response_model=TankPublic, status_code=201)
def create_tank(body: TankCreate, request: Request):
    return _tanks(request).create(body)


@router.get("/{name}", response_model=TankPublic)
async def get_tank(name: str, request: Request):
    return _tanks(request).public(name)


@router.patch("/{name}", response_model=TankPublic)
def update_tank(name: str, body: TankUpdate, request: Request):
    """Change a tank between trials (corners, camera, robot address, background, overrides ...)."""
    return _tanks(request).update(name, body)


@router.delete("/{name}", status_code=204)
def delete_tank(name: str, request: Request):
    _tanks(request).delete(name)
    return Response(status_code=204)


@router.post("/{name}/estop")
def emergency_stop(name: str, request: Request):
    """Emergency stop: the robot gets "stop and hold" at once and the running trial ends as stopped.
    Answers once the end is stored (``trial_id`` None when no trial was running)."""
    return _tanks(request).emergency_stop(name)


@router.get("/{name}/camera.jpg", responses={200: {"content": {"image/jpeg": {}}}})
async def camera_picture(name: str, request: Request):
    """The latest picture of the running trial's camera (scaled JPEG, a few per second). Headers:
    X-Camera-Width, X-Camera-Height (the camera's px, as the corners use), X-Scale, X-Trial-Time."""
    svc = _tanks(request).get(name)
    frame = svc.camera
    if frame is None or svc.active is None:
        why = ("no trial is running there" if svc.active is None else
               "its trial has no camera picture (a simulated tank tracked from the simulation's truth)")
        raise NotFound(f"tank {name} has no camera picture now: {why}; take a snapshot (GET .../snapshot.jpg)")
    return Response(frame.jpeg, media_type="image/jpeg", headers=_headers(frame.width_px, frame.height_px,
                    frame.scale, frame.t_s))


def _headers(w: int, h: int, scale: float, t_s: float | None = None) -> dict:
    out = {"X-Camera-Width": str(w), "X-Camera-Height": str(h), "X-Scale": f"{scale:.6f}",
           "Cache-Control": "no-store"}
    if t_s is not None:
        out["X-Trial-Time"] = f"{t_s:.3f}"
    return out


@router.get("/{name}/snapshot.jpg", responses={200: {"content": {"image/jpeg": {}}}})
def snapshot_picture(name: str, request: Request):
    """One full-size picture of the tank's camera for its calibration (opens the camera; between
    trials). A simulated tank gives its rendered camera. 409 with the reason if the camera gives none."""
    svc = _tanks(request).get(name)
    if svc.active is not None:
        raise Conflict(f"tank {name} is running trial {svc.active.trial_id}: its camera is in use; "
                       "calibrate between trials (the live picture is GET .../camera.jpg)")
    try:
        image = snapshot(svc.setup, svc.cfg)
    except CameraUnavailable as err:
        raise Conflict(str(err)) from None
    h, w = image.shape[:2]
    return Response(jpeg(image), media_type="image/jpeg", headers=_headers(w, h, 1.0))


@router.post("/{name}/background", response_model=TankPublic)
def capture_background(name: str, request: Request):
    """Photograph the empty tank (median of several frames), save it in the data folder and set it as
    the tank's background. Between trials; 409 with the reason if the camera gives no picture."""
    from server.tank.models import TankUpdate as Update

    tanks = _tanks(request)
    svc = tanks.get(name)
    if svc.active is not None:
        raise Conflict(f"tank {name} is running trial {svc.active.trial_id}; take the background between trials")
    try:
        image = take_background(svc.setup, svc.cfg)
    except CameraUnavailable as err:
        raise Conflict(str(err)) from None
    data = Path(request.app.state.settings.data_dir)
    rel = f"{BACKGROUNDS_DIR}/{name}.png"
    (data / BACKGROUNDS_DIR).mkdir(parents=True, exist_ok=True)
    (data / rel).write_bytes(png(image))
    return tanks.update(name, Update(background=rel))


@router.get("/{name}/background.png", responses={200: {"content": {"image/png": {}}}})
async def background_picture(name: str, request: Request):
    """The tank's background, as a PNG the service encodes from the decoded image; only an image in the
    data folder's backgrounds/ (or the one `tankside serve --background` names) is served."""
    svc = _tanks(request).get(name)
    bg = svc.setup.background
    settings = request.app.state.settings
    allowed = [(Path(settings.data_dir) / BACKGROUNDS_DIR).resolve()]
    if settings.background is not None:
        allowed.append(Path(settings.background).resolve())
    data = None if not bg else await run_in_threadpool(served_background, Path(bg), allowed)
    if data is None:
        raise NotFound(f"tank {name} has no background image in the data folder's {BACKGROUNDS_DIR}/; "
                       "take one (POST .../background)")
    return Response(data, media_type="image/png")


def install(app: FastAPI) -> None:
    app.include_router(router)

    @app.exception_handler(TankSetupError)
    async def _bad_setup(_request: Request, exc: TankSetupError):
        return JSONResponse({"detail": str(exc)}, status_code=422)
