"""BioTracker as the pose source: its tracked poses over TCP instead of Tankside's camera and tracker.

BioTracker (BioroboticsLab, the tracker of the RoboFish lab; its background-subtraction tracker with
networking enabled) *listens* on a TCP port (54444 by default) and writes one line per tracked frame to
every client that connects (docs/hardware.md, "BioTracker as the pose source", has the format in full):

    frame:<n>;polygon:<k>;<x>x<y>;...;fishcount:<m>;<entity>&<entity>&...;end\\n
    entity = <id>,<x_cm>,<y_cm>,<orientation_rad>,<orientation_deg>,<width>,<height>,<timestamp_ms>,<F|T>

The positions are in cm of BioTracker's rectified arena. :func:`parse_positions` reads one line (pure);
:func:`format_positions` writes one (for a stand-in BioTracker, tests/support/fake_biotracker.py).
:class:`BioTrackerSource` connects, reads the stream in a thread and gives the newest poses as a
:class:`PoseFrame` in Tankside's world frame; controller.hardware.world.RealTankWorld takes it in place of
a camera (``gives_poses``) and then skips the background and its own tracker.

Which entity is the replica: the one whose last field is ``T`` (the "isRobofish" flag), else the id in
``HardwareSettings.biotracker_robot_id``, else none (the robot's own odometry stands in, when fresh).
Fish fill the observation's slots in the order their ids first appear and keep their slot by id. An
entity whose position is not a finite number is lost this frame.
"""

from __future__ import annotations

import math
import queue
import socket
import threading
import time
from dataclasses import dataclass, field

from controller.hardware.robot_udp import AddressError, parse_address
from controller.hardware.settings import DEFAULT, HardwareSettings
from controller.tracking.sources import SourceError
from controller.world import Pose

PREFIX = "biotracker:"
DEFAULT_PORT = 54444
MAX_LINE_BYTES = 65536


class BioTrackerFormatError(ValueError):
    """A line that is not one of BioTracker's position messages; the message says where."""


@dataclass(frozen=True, slots=True)
class BioTrackerEntity:
    id: int
    x_cm: float
    y_cm: float
    orientation_rad: float
    width: float = math.nan
    height: float = math.nan
    timestamp_ms: int | None = None
    is_robot: bool = False


@dataclass(frozen=True, slots=True)
class BioTrackerMessage:
    frame: int
    polygon: list[tuple[float, float]]
    entities: list[BioTrackerEntity]


def _num(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise BioTrackerFormatError(f"{what} {text!r} is not a number") from None


def _keyed(token: str, key: str) -> int:
    k, sep, v = token.partition(":")
    if not sep or k.strip() != key:
        raise BioTrackerFormatError(f"expected '{key}:<n>', got {token!r}")
    try:
        return int(v)
    except ValueError:
        raise BioTrackerFormatError(f"{key} {v!r} is not an integer") from None


def _entity(text: str) -> BioTrackerEntity:
    f = [p.strip() for p in text.split(",")]
    if len(f) < 4:
        raise BioTrackerFormatError(f"an entity needs at least id,x,y,orientation_rad; got {text!r}")
    try:
        ident = int(f[0])
    except ValueError:
        raise BioTrackerFormatError(f"entity id {f[0]!r} is not an integer") from None
    x, y, rad = _num(f[1], "x_cm"), _num(f[2], "y_cm"), _num(f[3], "orientation_rad")
    width = _num(f[5], "width") if len(f) > 5 and f[5] else math.nan
    height = _num(f[6], "height") if len(f) > 6 and f[6] else math.nan
    ts = int(_num(f[7], "timestamp_ms")) if len(f) > 7 and f[7] else None
    flag = f[8].upper() if len(f) > 8 else "F"
    return BioTrackerEntity(ident, x, y, rad, width, height, ts, flag == "T")


def parse_positions(line: str) -> BioTrackerMessage:
    """One message of BioTracker's position stream (with or without its newline)."""
    tokens = [t for t in line.strip().split(";")]
    if not tokens or tokens[-1].strip() != "end":
        raise BioTrackerFormatError("a position message ends with ';end'")
    tokens = tokens[:-1]
    if len(tokens) < 3:
        raise BioTrackerFormatError("a position message has frame, polygon and fishcount")
    frame = _keyed(tokens[0], "frame")
    k = _keyed(tokens[1], "polygon")
    if k < 0 or len(tokens) < 3 + k:
        raise BioTrackerFormatError(f"polygon announces {k} vertices, the message has fewer")
    polygon = []
    for v in tokens[2:2 + k]:
        xs, sep, ys = v.partition("x")
        if not sep:
            raise BioTrackerFormatError(f"polygon vertex {v!r} is not <x>x<y>")
        polygon.append((_num(xs, "vertex x"), _num(ys, "vertex y")))
    m = _keyed(tokens[2 + k], "fishcount")
    rest = [t for t in tokens[3 + k:] if t.strip()]
    entities = [_entity(e) for t in rest for e in t.split("&") if e.strip()]
    if len(entities) != m:
        raise BioTrackerFormatError(f"fishcount {m} but {len(entities)} entities")
    return BioTrackerMessage(frame, polygon, entities)


def format_positions(frame: int, entities: list[BioTrackerEntity],
                     polygon: list[tuple[float, float]] = ()) -> str:
    """The message BioTracker writes for one frame (inverse of :func:`parse_positions`), newline included."""
    parts = [f"frame:{int(frame)}", f"polygon:{len(polygon)}"] + [f"{x:g}x{y:g}" for x, y in polygon]
    parts.append(f"fishcount:{len(entities)}")
    if entities:
        parts.append("&".join(
            f"{e.id},{e.x_cm:.4f},{e.y_cm:.4f},{e.orientation_rad:.5f},{math.degrees(e.orientation_rad):.3f},"
            f"{e.width:g},{e.height:g},{e.timestamp_ms if e.timestamp_ms is not None else 0},"
            f"{'T' if e.is_robot else 'F'}" for e in entities))
    return ";".join(parts) + ";end\n"


def to_world(x_cm: float, y_cm: float, rad: float, origin: str, width_cm: float, height_cm: float) -> Pose:
    """BioTracker's arena cm to the world frame (origin at the tank centre, y up; docs/method.md §1).

    ``origin="top_left"``: BioTracker's (0, 0) is the arena's top-left corner, y grows downwards, angles
    turn clockwise on screen, so y and the angle change sign; ``"centre"``: already the world frame."""
    if origin == "centre":
        return Pose(x_cm, y_cm, rad)
    if origin != "top_left":
        raise ValueError(f"biotracker_origin must be 'top_left' or 'centre', got {origin!r}")
    h = -rad
    h = math.atan2(math.sin(h), math.cos(h))
    return Pose(x_cm - 0.5 * width_cm, 0.5 * height_cm - y_cm, h)


@dataclass(slots=True)
class PoseFrame:
    """One frame of poses from an outside tracker, in the world frame (cm, rad)."""

    t_s: float
    fish: list[Pose | None]
    robot: Pose | None
    quality: float
    fish_quality: list[float]
    index: int
    frame: int
    captured_s: float = field(default=0.0)  # time.monotonic() when the message arrived


def parse_biotracker_address(text: str) -> tuple[str, int]:
    """``biotracker:HOST:PORT`` or ``biotracker:HOST`` (port 54444) as (host, port); SourceError on a bad one."""
    t = str(text).strip()
    body = t[len(PREFIX):] if t.lower().startswith(PREFIX) else t
    body = body.removeprefix("//")
    if not body:
        body = "127.0.0.1"
    if ":" not in body or (body.startswith("[") and body.endswith("]")):  # no port: BioTracker's default
        body = f"{body}:{DEFAULT_PORT}"
    try:
        return parse_address(body, option="biotracker")
    except AddressError as err:
        raise SourceError(str(err)) from None


def is_biotracker(text: str) -> bool:
    return str(text).strip().lower().startswith(PREFIX)


class BioTrackerSource:
    """Poses from a running BioTracker over TCP; see the module docstring.

    Connecting happens in ``__init__`` (SourceError "BioTracker is not listening on ..." when nothing
    accepts). ``read(timeout_s)`` returns the newest :class:`PoseFrame` not read yet, or None when none
    came within the timeout (``status`` stays "ok": that step is lost, the next one waits again) or the
    stream has ended (``status`` "failed: ...").
    """

    gives_poses = True
    reconnects = None  # FrameSource: it reopens no camera

    def __init__(self, address: str, *, n_fish: int, width_cm: float, height_cm: float,
                 settings: HardwareSettings = DEFAULT, timeout_s: float | None = None) -> None:
        self.host, self.port = parse_biotracker_address(address)
        self.address_text = f"{self.host}:{self.port}"
        self.n_fish = int(n_fish)
        self.width_cm, self.height_cm = float(width_cm), float(height_cm)
        self.origin = settings.biotracker_origin
        to_world(0.0, 0.0, 0.0, self.origin, 1.0, 1.0)  # a bad origin fails here, not in the thread
        self.robot_id = settings.biotracker_robot_id
        self.timeout_s = float(timeout_s if timeout_s is not None else settings.frame_timeout_s)
        try:
            self.sock = socket.create_connection((self.host, self.port), timeout=settings.biotracker_connect_timeout_s)
        except OSError as err:
            why = "connection refused" if isinstance(err, ConnectionRefusedError) else (str(err) or type(err).__name__)
            raise SourceError(f"BioTracker is not listening on {self.address_text} ({why}): start BioTracker "
                              "with networking enabled on that port") from None
        self.sock.settimeout(None)
        self.status = "ok"
        self.index = 0
        self.last: PoseFrame | None = None
        self.messages = 0
        self.bad_messages = 0
        self.last_error: str | None = None
        self._slots: dict[int, int] = {}
        self._t0: float | None = None
        self._q: queue.Queue = queue.Queue(maxsize=1)
        self._end_why: str | None = None  # set by the reader when the stream ended
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="biotracker-reader", daemon=True)
        self._thread.start()

    # -- the reader thread --------------------------------------------------------------------------
    def _put(self, item) -> None:
        try:
            self._q.get_nowait()  # the newest wins
        except queue.Empty:
            pass
        self._q.put(item)

    def _run(self) -> None:
        buf = b""
        why = "BioTracker closed the connection"
        while not self._stop.is_set():
            try:
                chunk = self.sock.recv(65536)
            except OSError as err:
                why = f"BioTracker connection lost: {err}"
                break
            if not chunk:
                break
            now = time.monotonic()
            buf += chunk
            *lines, buf = buf.split(b"\n")
            if len(buf) > MAX_LINE_BYTES:  # not BioTracker: a line that never ends
                self.bad_messages += 1
                buf = b""
            newest = None
            for raw in lines:
                if not raw.strip():
                    continue
                try:
                    newest = parse_positions(raw.decode("ascii", "replace"))
                    self.messages += 1
                except BioTrackerFormatError as err:
                    self.bad_messages += 1
                    self.last_error = str(err)
            if newest is not None:
                self._put((now, newest))
        if not self._stop.is_set():
            # the end never replaces the newest pose still waiting (it would lose the stream's last frame):
            # read() gives that pose first, then the end
            self._end_why = why
            if self._q.empty():
                self._q.put(("end", why))

    # -- poses ----------------------------------------------------------------------------------------
    def _pose_frame(self, now: float, msg: BioTrackerMessage) -> PoseFrame:
        fish: list[Pose | None] = [None] * self.n_fish
        robot: Pose | None = None
        for e in msg.entities:
            if not (math.isfinite(e.x_cm) and math.isfinite(e.y_cm)):
                continue
            rad = e.orientation_rad if math.isfinite(e.orientation_rad) else 0.0
            pose = to_world(e.x_cm, e.y_cm, rad, self.origin, self.width_cm, self.height_cm)
            if e.is_robot or (self.robot_id is not None and e.id == self.robot_id):
                robot = pose
                continue
            slot = self._slots.get(e.id)
            if slot is None:
                if len(self._slots) >= self.n_fish:
                    continue  # more fish than the trial has: the extra ones are not ours
                slot = self._slots[e.id] = len(self._slots)
            fish[slot] = pose
        fq = [1.0 if p is not None else 0.0 for p in fish]
        if self._t0 is None:
            self._t0 = now
        f = PoseFrame(now - self._t0, fish, robot, sum(fq) / max(1, len(fq)), fq, self.index, msg.frame, now)
        self.index += 1
        return f

    def read(self, timeout_s: float | None = None) -> PoseFrame | None:
        if self.status != "ok":
            return None
        if self._end_why is not None and self._q.empty():
            self.status = f"failed: {self._end_why}"
            return None
        try:
            now, item = self._q.get(timeout=self.timeout_s if timeout_s is None else timeout_s)
        except queue.Empty:
            return None
        if now == "end":
            self.status = f"failed: {item}"
            return None
        self.last = self._pose_frame(now, item)
        return self.last

    def stats(self) -> dict:
        return {"biotracker": self.address_text, "biotracker_messages": self.messages,
                "biotracker_bad_messages": self.bad_messages}

    def close(self) -> None:
        self._stop.set()
        try:
            self.sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.sock.close()
        self._thread.join(timeout=2.0)
        if self.status == "ok":
            self.status = "ended"
