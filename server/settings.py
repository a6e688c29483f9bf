"""The service's settings (host, port, database, data folder, tank, pace, token): one :class:`Settings`.

As in the FastAPI project template, ``Settings()`` reads the environment (pydantic-settings): each
field from ``TANKSIDE_<FIELD>`` (``TANKSIDE_HOST``, ``TANKSIDE_PORT``, ``TANKSIDE_TANK``,
``TANKSIDE_SIM_SPEED``, ``TANKSIDE_TOKEN``, ``TANKSIDE_TELEMETRY_HZ``, ``TANKSIDE_VIEWER``,
``TANKSIDE_VIEWER_PORT``, ``TANKSIDE_CAMERA``, ``TANKSIDE_TANK_CORNERS``, ``TANKSIDE_ROBOT_UDP``,
``TANKSIDE_BACKGROUND``), and the database, data folder, configuration and panel folder from
``TANKSIDE_DB``, ``TANKSIDE_DATA``, ``TANKSIDE_CONFIG`` and ``TANKSIDE_WEB``; an empty variable counts as
unset. ``tankside serve`` options override the environment. ``uvicorn server.app:create_app --factory``
(any ASGI runner) uses the environment alone.

They are separate from the controller's configuration (controller/config.py, the documented defaults),
which the service loads from ``config_path`` (:meth:`Settings.controller_config`) for every trial.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import AliasChoices, Field, ValidationError
from pydantic_settings import BaseSettings, SettingsConfigDict

# Tanks the service can drive. "sim": the simulated tank, prompts acknowledged by the simulated
# experimenter. "sim-manual": the simulated tank, but prompts wait for POST /api/trials/{id}/events,
# exactly as on a real tank. "real": the real tank (controller.hardware: camera, tracker, UDP robot link),
# prompts wait for the API.
TANKS = ("sim", "sim-manual", "real")
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")

DEFAULT_DATA_DIR = "tankside-data"
DB_FILE_NAME = "tankside.sqlite"
TRACKS_DIR_NAME = "tracks"


class SettingsError(ValueError):
    """Settings the service cannot start with; the message says what to change."""


def _env(field: str, variable: str) -> AliasChoices:
    """A field set by its name (options, code) or by the environment variable ``variable``."""
    return AliasChoices(field, variable)


class Settings(BaseSettings):
    """How the service runs. Paths may be relative (to the working directory at start)."""

    model_config = SettingsConfigDict(env_prefix="TANKSIDE_", env_ignore_empty=True, extra="forbid",
                                      frozen=True, populate_by_name=True)

    host: str = Field("127.0.0.1", min_length=1)
    port: int = Field(8000, ge=0, le=65535)
    db_url: str | None = Field(None, validation_alias=_env("db_url", "TANKSIDE_DB"),
                               description="any SQLAlchemy URL; default: SQLite file in data_dir")
    data_dir: Path = Field(Path(DEFAULT_DATA_DIR), validation_alias=_env("data_dir", "TANKSIDE_DATA"))
    tank: str = "sim"
    tanks: str = Field("", max_length=2000, description="the tank records this service serves, comma-separated "
                       "(two services on one database: each its own); default: every record")
    sim_speed: float = Field(1.0, gt=0, le=10000, description="simulated trials run this many times real time")
    token: str | None = Field(None, description="bearer token required by every changing request")
    # -- access (server/access/gate.py, server/access/tokens.py) --
    token_file: Path | None = Field(None, description="file holding the token (kept out of `ps`), instead of token")
    reads_need_token: bool | None = Field(None, description="reads, tracks and the live stream need the token "
                                          "too; default: yes beyond loopback")
    allowed_hosts: str = Field("", max_length=2000, description="host names besides IP addresses and localhost "
                               "the service answers to, comma-separated")
    allowed_origins: str = Field("", max_length=2000, description="web origins besides the service's own that may "
                                 "change data, comma-separated (e.g. https://lab.example)")
    max_body_bytes: int = Field(64 * 1024, ge=1024, le=64 * 1024 * 1024, description="largest request body accepted")
    db_timeout_s: float = Field(10.0, gt=0, le=600, description="a request waits this long for a locked database "
                                "before it is answered 503")
    config_path: Path | None = Field(None, validation_alias=_env("config_path", "TANKSIDE_CONFIG"),
                                     description="controller configuration TOML (documented defaults if None)")
    web_dir: Path | None = Field(None, validation_alias=_env("web_dir", "TANKSIDE_WEB"),
                                 description="the browser panel's folder; default: web/ of the checkout")
    telemetry_hz: float = Field(25.0, gt=0, le=10000, description="telemetry messages per second of wall time, at most")
    camera_fps: float = Field(4.0, ge=0, le=25, description="camera view: scaled JPEGs per second from each "
                              "trial's worker (0: none)")
    # -- the 3-D viewer (server/viewer/scene.py) --
    viewer: bool = Field(True, description="serve the 3-D view of the tank (viser) at /viewer/")
    viewer_port: int = Field(8081, ge=0, le=65535, description="viser's port on 127.0.0.1, served through /viewer/ "
                           "(0: any free port)")
    # -- the real tank (tank "real"; controller.hardware, docs/hardware.md) --
    camera: str | None = Field(None, description="camera: device index (0, 1 ...), video file or stream URL")
    tank_corners: str | None = Field(None, description="tank corners in px, 'x,y;x,y;x,y;x,y' clockwise from top-left")
    robot_udp: str | None = Field(None, description="the robot's UDP address 'host:port'")
    background: Path | None = Field(None, description="image of the empty tank (default: median of start-up frames)")

    # -- derived ---------------------------------------------------------------------------------------
    @property
    def database_url(self) -> str:
        if self.db_url:
            return self.db_url
        return f"sqlite:///{(self.data_dir / DB_FILE_NAME).resolve()}"

    @property
    def database_shared(self) -> bool:
        """The database may be shared with other services (``--db URL``): then no answer is cached
        from one commit to the next in this process (server/cache.py), as another service's commits
        would not invalidate it."""
        return self.db_url is not None

    @property
    def tracks_dir(self) -> Path:
        return self.data_dir / TRACKS_DIR_NAME

    @property
    def resolved_web_dir(self) -> Path:
        """The panel: ``web_dir``, else the copy an installed wheel carries (server/static/, made by
        setup.py), else web/ of the checkout."""
        if self.web_dir is not None:
            return self.web_dir
        packaged = Path(__file__).resolve().parent / "static"
        if (packaged / "index.html").is_file():
            return packaged
        return Path(__file__).resolve().parents[1] / "web"

    @property
    def loopback(self) -> bool:
        return self.host in LOOPBACK_HOSTS

    @property
    def token_for_reads(self) -> bool:
        """Reads, track files and the live stream need the token (default: beyond loopback)."""
        return (not self.loopback) if self.reads_need_token is None else self.reads_need_token

    def service_token(self) -> str | None:
        """``token``, else the first line of ``token_file`` (raises SettingsError naming the file)."""
        if self.token is not None or self.token_file is None:
            return self.token
        try:
            lines = Path(self.token_file).read_text().splitlines()
        except (OSError, UnicodeDecodeError) as err:
            raise SettingsError(f"cannot read the token file {self.token_file}: "
                                f"{getattr(err, 'strerror', None) or err}") from None
        token = lines[0].strip() if lines else ""
        if not token:
            raise SettingsError(f"the token file {self.token_file} is empty")
        return token

    def check_data_folder(self) -> None:
        """The data folder (and the SQLite file in it) can be written: else one line naming it."""
        import os
        import tempfile

        folder = Path(self.data_dir)
        try:
            folder.mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=folder, prefix=".tankside-write-check-"):
                pass
        except OSError as err:
            raise SettingsError(f"the data folder {folder} cannot be written ({err.strerror or err}); choose "
                                "another with --data or TANKSIDE_DATA, or make it writable") from None
        db_file = folder / DB_FILE_NAME
        if not self.db_url and db_file.exists() and not os.access(db_file, os.W_OK):
            raise SettingsError(f"the database {db_file} is read-only; make it writable or choose another "
                                "data folder with --data")

    @staticmethod
    def split_list(text: str) -> tuple[str, ...]:
        return tuple(p.strip() for p in text.split(",") if p.strip())

    def check(self) -> Settings:
        """Refuse settings that are unsafe or unusable (raises SettingsError with one line)."""
        if self.tank not in TANKS:
            raise SettingsError(f"tank {self.tank!r} is not available; choose one of {', '.join(TANKS)}")
        if self.db_url is not None:
            from sqlalchemy.engine import make_url
            from sqlalchemy.exc import ArgumentError

            try:
                make_url(self.db_url)
            except ArgumentError:
                raise SettingsError(f"--db {self.db_url!r} is not a database URL; give e.g. "
                                    "sqlite:///path/tankside.sqlite or postgresql+psycopg://user@host/name") from None
        token = self.service_token()
        if not self.loopback and not token:
            raise SettingsError(
                f"refusing to listen on {self.host}: another address than 127.0.0.1 needs a token "
                "(TANKSIDE_TOKEN, --token-file FILE or --token T); requests then need 'Authorization: Bearer T'"
            )
        if token is not None and len(token) < 8:
            raise SettingsError("the token must have at least 8 characters")
        if self.config_path is not None and not Path(self.config_path).is_file():
            raise SettingsError(f"configuration file not found: {self.config_path}")
        if self.tank == "real":
            self._check_real_tank()
        return self

    def _check_real_tank(self) -> None:
        """The real tank's set-up, checked without opening the camera (it is opened for each trial)."""
        from controller.hardware.robot_udp import AddressError, parse_address, resolve
        from controller.tracking.calibration import Calibration, CalibrationError

        missing = [f"{opt} ({env})" for opt, env, v in (
            ("--camera", "TANKSIDE_CAMERA", self.camera),
            ("--tank-corners", "TANKSIDE_TANK_CORNERS", self.tank_corners),
            ("--robot-udp", "TANKSIDE_ROBOT_UDP", self.robot_udp)) if not v]
        if missing:
            raise SettingsError(
                "the real tank needs " + ", ".join(missing) + ": the camera (device index, video file or "
                "stream URL), the tank corners 'x,y;x,y;x,y;x,y' in px clockwise from the top-left, and "
                "the robot's host:port (docs/hardware.md)"
            )
        from controller.hardware.trial import camera_kind
        from controller.hardware.world import HardwareError

        try:  # a device index, a video file, a stream URL, basler:SERIAL or biotracker:HOST:PORT
            camera_kind(self.camera)
        except HardwareError as err:
            raise SettingsError(str(err)) from None
        try:
            Calibration.from_text(self.tank_corners)
        except CalibrationError as err:
            msg = str(err)
            raise SettingsError(msg if msg.startswith("--tank-corners") else f"--tank-corners: {msg}") from None
        try:
            resolve(*parse_address(self.robot_udp, option="--robot-udp"), option="--robot-udp")
        except AddressError as err:
            raise SettingsError(str(err)) from None
        if self.background is not None:
            from controller.hardware.world import HardwareError, load_background

            try:
                load_background(self.background)
            except HardwareError as err:
                raise SettingsError(f"--background: {err}") from None

    # -- sources ---------------------------------------------------------------------------------------
    @classmethod
    def build(cls, **values) -> Settings:
        """From keyword values (None = default); raises SettingsError naming the bad value."""
        clean = {k: v for k, v in values.items() if v is not None}
        try:
            return cls(**clean)
        except ValidationError as err:
            e = err.errors()[0]
            key = ".".join(str(p) for p in e["loc"])
            raise SettingsError(f"bad setting {key}: {e['msg']}") from None

    @classmethod
    def from_env(cls) -> Settings:
        """From the environment alone (TANKSIDE_* variables); raises SettingsError naming the bad value."""
        return cls.build()

    def controller_config(self):
        """The controller configuration every trial starts from: ``config_path``, or the documented
        defaults (raises controller.config.ConfigError with one line)."""
        from controller.config import load_config

        return load_config(self.config_path)
