"""A trial on the real tank: the same TrialRun (controller.loop) over a RealTankWorld.

    run = real_trial(cfg, "competent", seed, "trial.hdf5", camera="0", tank_corners="x,y;x,y;x,y;x,y",
                     robot_udp="robot-bridge.local:9000", experimenter=ManualExperimenter())

Mirrors controller.loop.simulated_trial: the same seeds for the behaviour, the same timeline, the same
track file; the experimenter acknowledges the prompts (door, lid, box) through ``run.acknowledge``. The
world's own events (camera lost / back, tracking losses) go into the trial's events and the track file,
and the camera and link counters are stored with the track as the parameter ``hardware``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from controller.config import TanksideConfig
from controller.experimenter import Experimenter, ManualExperimenter
from controller.hardware.basler import BaslerCamera, is_basler, parse_basler
from controller.hardware.biotracker import BioTrackerSource, is_biotracker, parse_biotracker_address
from controller.hardware.camera import ReconnectingCamera
from controller.hardware.robot_udp import AddressError, UdpRobotLink
from controller.hardware.settings import DEFAULT, HardwareSettings
from controller.hardware.world import HardwareError, RealTankWorld, load_background
from controller.loop import TrialPlan, TrialRun
from controller.trial_log import Event
from controller.tracking.calibration import Calibration, CalibrationError
from controller.tracking.sources import LiveCameraSource, SourceError, VideoFileSource


class RealTrialRun(TrialRun):
    """TrialRun over a RealTankWorld: records the world's events and, at the end, its counters."""

    def __init__(self, cfg: TanksideConfig, *, world: RealTankWorld, **kw) -> None:
        super().__init__(cfg, world=world, **kw)
        world.on_event = self._world_event

    def _world_event(self, ev: Event) -> None:
        ev = Event(self.t_s, ev.type, ev.text, prompt_kind=ev.prompt_kind, stage=ev.stage,
                   end_reason=ev.end_reason)  # on the trial's clock
        self.events.append(ev)
        self.writer.add_event(ev)

    def finish(self) -> dict | None:
        self.writer.set_attr("hardware", self.world.stats())
        return super().finish()


def camera_kind(camera: str) -> str:
    """What a camera text names, checked without opening it: "basler" (``basler:SERIAL`` or a bare Basler
    serial), "biotracker" (``biotracker:HOST:PORT``), "device" (an index), "url", "file"; HardwareError
    (one line) for anything else."""
    text = str(camera).strip()
    if is_biotracker(text):
        try:
            parse_biotracker_address(text)
        except SourceError as err:
            raise HardwareError(f"--camera: {err}") from None
        return "biotracker"
    if is_basler(text):
        try:
            parse_basler(text)
        except SourceError as err:
            raise HardwareError(f"--camera: {err}") from None
        return "basler"
    if text.isdigit():
        return "device"
    if "://" in text:
        return "url"
    if Path(text).is_file():
        return "file"
    raise HardwareError(f"--camera {text!r}: not a device index (0, 1 ...), an existing video file, a stream URL, "
                        "basler:SERIAL or biotracker:HOST:PORT")


def open_camera(camera: str, settings: HardwareSettings = DEFAULT, fps: float | None = None, *,
                n_fish: int = 1, tank_cm: tuple[float, float] = (100.0, 100.0)):
    """A FrameSource for ``camera``: a device index ("0"), a video file, a stream URL (rtsp://, http://), a
    Basler camera (``basler:SERIAL``, controller.hardware.basler) -- or BioTracker's pose stream
    (``biotracker:HOST:PORT``, controller.hardware.biotracker; ``n_fish`` and the tank's size ``tank_cm``
    map its poses). A live camera is reopened in the background when it fails (``settings.camera_retry_s``)."""
    text = str(camera).strip()
    kind = camera_kind(text)
    try:
        if kind == "biotracker":
            return BioTrackerSource(text, n_fish=n_fish, width_cm=tank_cm[0], height_cm=tank_cm[1], settings=settings)
        if kind == "basler":
            spec = parse_basler(text, settings)

            def basler() -> BaslerCamera:
                return BaslerCamera(spec, timeout_s=settings.frame_timeout_s, settings=settings)

            first = basler()
            if settings.camera_retry_s > 0:
                return ReconnectingCamera(basler, settings.camera_retry_s, first=first)
            return first
        if text.isdigit() or "://" in text:
            device = int(text) if text.isdigit() else text

            def opener() -> LiveCameraSource:
                return LiveCameraSource(device, timeout_s=settings.frame_timeout_s)

            first = opener()
            if settings.camera_retry_s > 0:  # reopened in the background if it fails mid-trial
                return ReconnectingCamera(opener, settings.camera_retry_s, first=first)
            return first
        if Path(text).is_file():
            return VideoFileSource(text, fps=fps)
    except SourceError as err:
        raise HardwareError(f"--camera: {err}") from None
    raise HardwareError(f"--camera {text!r}: not a device index (0, 1 ...), an existing video file or a stream URL")


def trial_on_world(cfg: TanksideConfig, mode: str | None, seed: int, track_path: str | Path | None,
                   world: RealTankWorld, *, experimenter: Experimenter | None = None,
                   extra_attrs: dict | None = None) -> RealTrialRun:
    """The trial over an already built world (e.g. one fed by the robot emulator's camera)."""
    seeds = np.random.SeedSequence(seed).spawn(3)  # as simulated_trial: seeds[1] drives the behaviour
    return RealTrialRun(
        cfg,
        plan=TrialPlan(mode=mode, seed=seed, use_start_box=world.has_robot and mode is not None),
        world=world,
        track_path=track_path,
        experimenter=experimenter if experimenter is not None else ManualExperimenter(),
        behaviour_rng=np.random.default_rng(seeds[1]),
        extra_attrs={"world": "real", **(extra_attrs or {})},
    )


def real_trial(
    cfg: TanksideConfig,
    mode: str | None,
    seed: int,
    track_path: str | Path | None,
    *,
    camera: str,
    tank_corners: str | None,
    robot_udp: str | None,
    experimenter: Experimenter | None = None,
    n_fish: int = 1,
    background: str | None = None,
    fps: float | None = None,
    settings: HardwareSettings = DEFAULT,
) -> RealTrialRun:
    """A trial on the real tank. ``camera``: device index, video file or stream URL; ``tank_corners``:
    ``"x,y;x,y;x,y;x,y"`` px clockwise from the top-left (not needed with BioTracker); ``robot_udp``: ``"host:port"`` of the robot
    (None: fish only, ``mode`` must be None); ``background``: an image of the empty tank (else the median of
    start-up frames). Raises HardwareError (a ValueError) with a one-line message on a bad set-up."""
    if mode is not None and robot_udp is None:
        raise HardwareError(f"mode {mode!r} needs the robot: give --robot-udp host:port")
    poses_only = camera_kind(camera) == "biotracker"  # BioTracker gives cm: no calibration needed
    cal = None
    if tank_corners or not poses_only:
        try:
            cal = Calibration.from_text(tank_corners, cfg.tank.width_cm, cfg.tank.height_cm)
        except CalibrationError as err:
            raise HardwareError(str(err)) from None
    bg = load_background(background) if background is not None else None
    link = None
    if robot_udp is not None:
        try:
            link = UdpRobotLink(robot_udp, cfg, settings=settings)
        except AddressError as err:
            raise HardwareError(str(err)) from None
    try:
        source = open_camera(camera, settings, fps, n_fish=n_fish, tank_cm=(cfg.tank.width_cm, cfg.tank.height_cm))
    except HardwareError:
        if link is not None:
            link.close()
        raise
    try:
        world = RealTankWorld(cfg, source, cal, link, n_fish=n_fish, background=bg, settings=settings)
        return trial_on_world(cfg, mode, seed, track_path, world, experimenter=experimenter, extra_attrs={
            "camera": str(camera), "tank_corners_px": cal.as_text() if cal is not None else "", "robot_udp": robot_udp or "",
            "background": str(background) if background else "median of start-up frames",
        })
    except BaseException:
        if link is not None:
            link.close()
        source.close()
        raise
