"""One tank's set-up as the service uses it (from its record or from ``tankside serve --tank ...``), and
the pictures taken for its calibration: a snapshot of the camera and the background (the empty tank).

``TankSetup`` is immutable; editing a tank (PATCH /api/tanks/{name}) makes a new one for its service.
For the calibration drawn in the panel, :meth:`TankSetup.calibration_json` gives the corners in camera
pixels and the homography world cm -> px (docs/tracking.md, the calibration), so the browser can draw the
tank's grid and the tracked poses over the camera picture.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from server.tank.models import DEFAULT_TANK

SNAPSHOT_TIMEOUT_S = 5.0  # a snapshot waits this long for the camera's first frame
BACKGROUND_FRAMES = 15  # the background is the median of this many frames ...
BACKGROUND_INTERVAL_S = 0.1  # ... this far apart


class CameraUnavailable(RuntimeError):
    """The tank's camera did not give a picture; the message says why."""


@dataclass(frozen=True)
class TankSetup:
    name: str
    kind: str = "sim"  # sim | sim-manual | real
    tracking: str = "truth"  # simulated tanks: truth, or camera (tracked on the rendered frames)
    camera: str | None = None
    corners: str | None = None
    robot_udp: str | None = None
    background: str | None = None
    sim_speed: float = 1.0
    overrides: dict = field(default_factory=dict)
    record_video: bool = True  # camera trials record their video (docs/video.md)
    video: dict = field(default_factory=dict)  # the video settings (controller.video.VideoSettings)

    @classmethod
    def from_settings(cls, settings) -> TankSetup:
        """The default tank, as `tankside serve --tank ... --camera ... --tank-corners ...` gives it."""
        return cls(name=DEFAULT_TANK, kind=settings.tank, camera=settings.camera, corners=settings.tank_corners,
                   robot_udp=settings.robot_udp,
                   background=None if settings.background is None else str(Path(settings.background).resolve()),
                   sim_speed=settings.sim_speed)

    @classmethod
    def from_record(cls, tank, default_speed: float, data_dir: Path) -> TankSetup:
        bg, camera = tank.background, tank.camera
        if bg and not Path(bg).is_absolute():
            bg = str((Path(data_dir) / bg).resolve())
        if camera and _is_file_camera(camera) and not Path(camera.strip()).is_absolute():
            camera = str((Path(data_dir) / camera.strip()).resolve())  # a video file in the data folder
        return cls(name=tank.name, kind=tank.kind, tracking=tank.tracking or "truth", camera=camera,
                   corners=tank.corners, robot_udp=tank.robot_udp, background=bg,
                   sim_speed=tank.sim_speed or default_speed, overrides=dict(tank.config or {}),
                   record_video=True if tank.record_video is None else bool(tank.record_video),
                   video=dict(tank.video or {}))

    def config(self, base_path):
        """The controller configuration of this tank's trials: the service's file, then the overrides."""
        from controller.config import load_config

        return load_config(base_path, overrides=self.overrides or None)

    @property
    def sim_camera(self) -> bool:
        return self.kind != "real" and self.tracking == "camera"

    # -- the calibration -------------------------------------------------------------------------------
    def corners_px(self, cfg=None) -> list[tuple[float, float]] | None:
        """The tank's corners in camera px: the record's, or for a simulated camera those it renders."""
        if self.kind == "real":
            if not self.corners:
                return None
            from controller.tracking.calibration import parse_corners

            return parse_corners(self.corners)
        if not self.sim_camera and not self.corners:
            return None
        if self.corners:
            from controller.tracking.calibration import parse_corners

            return parse_corners(self.corners)
        return simulated_corners_px(cfg)

    def calibration_json(self, cfg=None) -> dict | None:
        """{corners_px, cm_to_px (3x3, row-major), width_cm, height_cm}, or None without a calibration."""
        from controller.config import TanksideConfig
        from controller.tracking.calibration import Calibration, CalibrationError

        cfg = cfg or TanksideConfig()
        try:
            pts = self.corners_px(cfg)
            if pts is None:
                return None
            cal = Calibration(pts, cfg.tank.width_cm, cfg.tank.height_cm)
        except (CalibrationError, ValueError):
            return None
        return {"corners_px": [[round(x, 2), round(y, 2)] for x, y in cal.corners_px],
                "cm_to_px": [round(v, 9) for v in cal.Hinv.ravel().tolist()],
                "width_cm": cfg.tank.width_cm, "height_cm": cfg.tank.height_cm}


def _is_file_camera(text: str) -> bool:
    from controller.hardware.trial import is_basler, is_biotracker

    t = text.strip()
    return not (t.isdigit() or "://" in t or is_basler(t) or is_biotracker(t))


def setup_sim_camera(setup: TankSetup) -> bool:
    return setup.sim_camera


def video_settings_of(setup: TankSetup):
    """The video settings of the tank's trials (controller.video.VideoSettings), None when its trials
    record none: recording turned off, or the tank is not tracked from a camera of ours."""
    from controller.video.settings import video_settings

    camera = setup.sim_camera or (setup.kind == "real" and not (setup.camera or "").strip().startswith("biotracker:"))
    return video_settings(setup.video) if camera and setup.record_video else None


def simulated_corners_px(cfg) -> list[tuple[float, float]]:
    """Where the simulated camera (controller.sim.camera, ``cfg.camera``) renders the tank's corners."""
    return _corners(cfg)


def _corners(cfg) -> list[tuple[float, float]]:
    cam, tank = cfg.camera, cfg.tank
    res = cam.resolution_px
    span = max(tank.width_cm, tank.height_cm) + 2 * cam.margin_cm
    s = res / span
    x0, y0 = -span / 2, span / 2
    hw, hh = tank.width_cm / 2, tank.height_cm / 2

    def px(x, y):
        return ((x - x0) * s - 0.5, (y0 - y) * s - 0.5)

    return [px(-hw, hh), px(hw, hh), px(hw, -hh), px(-hw, -hh)]


# -- pictures for the calibration -----------------------------------------------------------------------
def _render_empty(cfg, n: int = 1) -> np.ndarray:
    """A simulated tank's empty camera (the median of ``n`` rendered frames), read-only. It depends only on
    the camera's and the tank's configuration, so each is rendered once (about 0.2-0.3 s of CPU) and kept."""
    return _empty_picture(cfg.camera.model_dump_json(), cfg.tank.model_dump_json(), type(cfg.camera),
                          type(cfg.tank), n)


@functools.lru_cache(maxsize=4)  # a few tanks' pictures (each about 1 MB at the default 1024 px)
def _empty_picture(camera_json: str, tank_json: str, camera_type, tank_type, n: int) -> np.ndarray:
    from controller.sim.camera import CameraRenderer

    r = CameraRenderer(camera_type.model_validate_json(camera_json), tank_type.model_validate_json(tank_json), seed=1)
    frames = [r.render([]) for _ in range(n)]
    picture = frames[0] if n == 1 else np.median(np.stack(frames), axis=0).astype(np.uint8)
    picture.setflags(write=False)
    return picture


def snapshot(setup: TankSetup, cfg) -> np.ndarray:
    """One grey picture of the tank's camera (a simulated tank: its rendered, empty camera). Opens and
    closes the camera; raises CameraUnavailable with the reason."""
    if setup.kind != "real":
        return _render_empty(cfg)
    source = _open(setup, cfg)
    try:
        frame = source.read(SNAPSHOT_TIMEOUT_S)
        if frame is None:
            raise CameraUnavailable(f"camera {setup.camera}: no frame within {SNAPSHOT_TIMEOUT_S:.0f} s "
                                    f"({source.status})")
        return np.asarray(frame.image)
    finally:
        source.close()


def take_background(setup: TankSetup, cfg) -> np.ndarray:
    """The empty tank: the median of BACKGROUND_FRAMES frames (everything that moves is removed)."""
    if setup.kind != "real":
        return _render_empty(cfg, 3)
    from controller.hardware.world import HardwareError, sample_background

    source = _open(setup, cfg)
    try:
        return sample_background(source, BACKGROUND_FRAMES, BACKGROUND_INTERVAL_S, SNAPSHOT_TIMEOUT_S)
    except HardwareError as err:
        raise CameraUnavailable(f"camera {setup.camera}: {err}") from None
    finally:
        source.close()


def _open(setup: TankSetup, cfg):
    from controller.hardware.trial import open_camera
    from controller.hardware.world import HardwareError

    if not setup.camera:
        raise CameraUnavailable(f"tank {setup.name} has no camera; set one (PATCH /api/tanks/{setup.name})")
    if setup.camera.strip().startswith("biotracker:"):
        raise CameraUnavailable(f"tank {setup.name} takes poses from BioTracker: there is no picture to calibrate")
    try:
        return open_camera(setup.camera, fps=1.0 / cfg.dt_s)
    except (HardwareError, ValueError, OSError) as err:
        raise CameraUnavailable(f"camera {setup.camera}: {str(err).removeprefix('--camera: ')}") from None


def jpeg(image: np.ndarray, quality: int = 85) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise CameraUnavailable("the picture could not be encoded")
    return buf.tobytes()


def png(image: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise CameraUnavailable("the picture could not be encoded")
    return buf.tobytes()
