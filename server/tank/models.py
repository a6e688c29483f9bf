"""Tanks as rows: the table, its request bodies and answers, and the checks of a tank's set-up.

A service drives several tanks (server/tank/registry.py, one :class:`server.tank.service.TankService` each). Each tank
is a row: its ``name`` (the key, in URLs), its ``kind`` (``sim``, ``sim-manual`` or ``real``), for a
simulated tank whether it is tracked through its rendered camera (``tracking = "camera"``, as
``tankside simulate --camera``) or from the simulation's truth, for a real tank its camera, corners,
robot address and background image, and configuration overrides (nested like the TOML configuration,
applied over the service's ``--config`` for every trial on that tank). The tank ``default`` is created
from ``tankside serve --tank ...`` when missing, later changed only by the options given (server/tank/registry.py).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import field_validator, model_validator
from sqlalchemy import JSON, Column
from sqlmodel import Field, SQLModel

from server.models import UTCDateTime, _Input, utcnow
from server.settings import TANKS

DEFAULT_TANK = "default"  # the tank `tankside serve --tank ...` makes; trials start here unless told
TANK_KINDS = TANKS  # sim, sim-manual, real: the kinds `tankside serve --tank` offers (server/settings.py)
TRACKING_KINDS = ("truth", "camera")
NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"

TankKind = Literal[TANK_KINDS]
TrackingKind = Literal[TRACKING_KINDS]


class TankSetupError(ValueError):
    """A tank set-up that cannot run trials; the message names the field and what to fix."""


def check_corners_text(text: str) -> str:
    """``"x,y;x,y;x,y;x,y"``: four points, convex, clockwise from the top-left; the same text back,
    or TankSetupError with the reason (not four, not convex, not clockwise ...)."""
    from controller.tracking.calibration import Calibration, CalibrationError

    try:
        Calibration.from_text(text)
    except CalibrationError as err:
        raise TankSetupError(f"corners: {str(err).removeprefix('--tank-corners: ')}") from None
    return text


def check_camera_text(text: str) -> str:
    """A device index, URL, basler: or biotracker: text is checked here; a video file by the registry,
    which knows the data folder it must be in (server/tank/paths.py)."""
    from controller.hardware.trial import camera_kind, is_basler, is_biotracker
    from controller.hardware.world import HardwareError

    t = text.strip()
    if not (t.isdigit() or "://" in t or is_basler(t) or is_biotracker(t)):
        return text
    try:
        camera_kind(text)
    except HardwareError as err:
        raise TankSetupError(f"camera: {str(err).removeprefix('--camera: ')}") from None
    return text


def check_robot_text(text: str) -> str:
    from controller.hardware.robot_udp import AddressError, parse_address

    try:
        parse_address(text, option="robot_udp")
    except AddressError as err:
        raise TankSetupError(str(err)) from None
    return text


def check_overrides(overrides: dict | None) -> None:
    """Overrides must make a valid configuration (the same check as a TOML file's)."""
    if not overrides:
        return
    from controller.config import ConfigError, config_from_dict

    try:
        config_from_dict(overrides)
    except ConfigError as err:
        raise TankSetupError(f"config: {err}") from None


class TankFields(SQLModel):
    kind: TankKind = "sim"
    tracking: TrackingKind = "truth"
    camera: str | None = Field(default=None, max_length=500)
    corners: str | None = Field(default=None, max_length=200)
    robot_udp: str | None = Field(default=None, max_length=300)
    background: str | None = Field(default=None, max_length=500)
    sim_speed: float | None = Field(default=None, ge=0.01, le=10000)  # times real time (5e-324 overflows)
    description: str | None = Field(default=None, max_length=500)
    record_video: bool = True  # a camera-tracked tank records every trial's video (docs/video.md)


def check_video(value: dict | None) -> dict | None:
    """A tank's ``video`` settings (codec, quality ...: controller.video.VideoSettings); ValueError says why."""
    if value is not None:
        from controller.video.settings import video_settings

        video_settings(value)
    return value


class TankCreate(TankFields, _Input):
    # schema_extra: SQLModel's own ``regex`` is not passed on to pydantic (the name rule was not checked)
    name: str = Field(min_length=1, max_length=64, schema_extra={"pattern": NAME_PATTERN})
    config: dict[str, Any] | None = None
    video: dict[str, Any] | None = None

    @field_validator("video")
    @classmethod
    def _video_ok(cls, v: dict | None) -> dict | None:
        return check_video(v)

    @field_validator("camera", "corners", "robot_udp", "background")
    @classmethod
    def _blank_is_none(cls, v: str | None) -> str | None:
        return v or None

    @model_validator(mode="after")
    def _usable(self) -> "TankCreate":
        check_setup(self.kind, self.camera, self.corners, self.robot_udp, self.config)
        return self


class TankUpdate(_Input):
    kind: TankKind | None = None
    tracking: TrackingKind | None = None
    camera: str | None = Field(default=None, max_length=500)
    corners: str | None = Field(default=None, max_length=200)
    robot_udp: str | None = Field(default=None, max_length=300)
    background: str | None = Field(default=None, max_length=500)
    sim_speed: float | None = Field(default=None, ge=0.01, le=10000)
    description: str | None = Field(default=None, max_length=500)
    config: dict[str, Any] | None = None
    record_video: bool | None = None
    video: dict[str, Any] | None = None

    @field_validator("video")
    @classmethod
    def _video_ok(cls, v: dict | None) -> dict | None:
        return check_video(v)


def check_setup(kind: str, camera: str | None, corners: str | None, robot_udp: str | None,
                config: dict | None) -> None:
    """What a tank of ``kind`` needs, checked without opening the camera (raises TankSetupError)."""
    if camera:
        check_camera_text(camera)
    if corners:
        check_corners_text(corners)
    if robot_udp:
        check_robot_text(robot_udp)
    check_overrides(config)
    if kind == "real":
        biotracker = bool(camera) and camera.strip().startswith("biotracker:")
        missing = [n for n, v in (("camera", camera), ("robot_udp", robot_udp),
                                  ("corners", corners or ("-" if biotracker else None))) if not v]
        if missing:
            raise TankSetupError("a real tank needs " + ", ".join(missing) + " (camera: device index, video, "
                                 "URL or basler:SERIAL; corners 'x,y;x,y;x,y;x,y' clockwise from the top-left; "
                                 "robot_udp host:port)")


class TankRow(TankFields, table=True):
    """A row of the table ``tank`` (migration 0006): one tank the service drives."""

    __tablename__ = "tank"
    name: str = Field(primary_key=True, max_length=64)
    kind: str = Field(default="sim", max_length=16)
    tracking: str = Field(default="truth", max_length=16)
    config: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON))
    video: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON))  # migration 0008
    created_at: datetime = Field(default_factory=utcnow)
    updated_at: datetime = Field(default_factory=utcnow)


class TankPublic(TankFields):
    name: str
    config: dict[str, Any] | None
    video: dict[str, Any] | None = None
    created_at: UTCDateTime
    updated_at: UTCDateTime
    default: bool  # the tank of `tankside serve --tank ...`
    live: dict[str, Any]  # state, trial, trial clock, prompts waiting (TankService.overview)


__all__ = ["DEFAULT_TANK", "TANK_KINDS", "TankRow", "TankCreate", "TankPublic", "TankSetupError", "TankUpdate",
           "check_corners_text", "check_setup"]
