"""The robot link over UDP: one small JSON datagram per control step, odometry reports back (docs/hardware.md).

Controller -> robot, once per control step (UTF-8 JSON, one object per datagram, about 120 bytes)::

    {"v": 1, "seq": 17, "t_s": 12.345, "target_cm": [10.5, -3.25], "speed_cap_cm_s": 12.0,
     "robot_pose": [4.1, -2.0, 1.571]}

- ``v``: protocol version (1).
- ``seq``: 1, 2, 3 ... per link; a datagram whose seq is not above the last one accepted from the same
  sender address is stale (reordered or duplicated) and must be ignored. A new link has a new source port.
- ``t_s``: the sender's monotonic clock, s since the link opened (for the robot's logs and latency).
- ``target_cm``: where to go, world cm (origin at the tank centre, y up), already clamped
  ``robot.target_margin_cm`` inside the walls; ``null`` means stop and hold still.
- ``speed_cap_cm_s``: the speed limit for this step (0 .. ``robot.speed_cap_cm_s``).
- ``robot_pose``: the replica's pose as the camera tracked it this step ``[x_cm, y_cm, heading_rad]``, or
  ``null`` when it was not seen; the robot may use it to correct its odometry (the camera is the truth).

Robot -> controller (optional), to the address the commands come from::

    {"seq": 5, "x_cm": 4.2, "y_cm": -2.1, "heading_rad": 1.56, "ack": 17}

``seq`` counts the robot's reports; ``ack`` (optional) is the seq of the last command applied, from which
the link measures the round trip. Reports from any other address than the robot's are ignored.

Never blocking: the socket is non-blocking, a full send buffer drops the datagram (counted) and errors
are counted, never raised, so the control loop can not wait on the robot. The robot must stop by itself
when commands stop arriving (a watchdog, ``HardwareSettings.robot_watchdog_s``).
"""

from __future__ import annotations

import json
import math
import socket
import time
from collections import OrderedDict
from dataclasses import dataclass

from controller.config import TanksideConfig
from controller.hardware.settings import DEFAULT, HardwareSettings
from controller.robot.link import LinkCapabilities
from controller.world import Pose

PROTOCOL_VERSION = 1


class AddressError(ValueError):
    """A ``host:port`` that cannot be used; the message says what to fix."""


def parse_address(text: str, *, option: str = "--robot-udp", any_port: bool = False) -> tuple[str, int]:
    """``"host:port"`` (or ``"[v6addr]:port"``) -> (host, port); raises AddressError naming the problem.
    ``any_port``: port 0 (the system picks a free one) is allowed, for listening sockets."""
    s = str(text).strip()
    if s.startswith("["):
        host, sep, rest = s[1:].partition("]")
        if not sep or not rest.startswith(":"):
            raise AddressError(f"{option}: {text!r} is not '[ipv6]:port'")
        port_text = rest[1:]
    else:
        host, sep, port_text = s.rpartition(":")
        if not sep:
            raise AddressError(f"{option}: {text!r} is not 'host:port' (e.g. robot-bridge.local:9000)")
    if not host:
        raise AddressError(f"{option}: {text!r} has no host (e.g. robot-bridge.local:9000)")
    try:
        port = int(port_text)
    except ValueError:
        raise AddressError(f"{option}: port {port_text!r} in {text!r} is not a number") from None
    if not (0 if any_port else 1) <= port <= 65535:
        raise AddressError(f"{option}: port {port} in {text!r} is not in 1..65535")
    return host, port


def resolve(host: str, port: int, *, option: str = "--robot-udp") -> tuple[int, tuple]:
    """(address family, socket address) of a UDP peer; raises AddressError when the host is unknown."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except socket.gaierror as err:
        raise AddressError(f"{option}: cannot resolve host {host!r} ({err.strerror})") from None
    # IPv4 first when the name has both (a robot bridge on a LAN usually listens on IPv4 only)
    infos.sort(key=lambda info: 0 if info[0] == socket.AF_INET else 1)
    family, _, _, _, addr = infos[0]
    return family, addr


@dataclass(slots=True)
class OdometryReport:
    """The robot's own idea of its pose (world cm, rad); ``received_s`` on the link's clock."""

    seq: int
    pose: Pose
    received_s: float
    ack: int | None = None


def encode_command(seq: int, t_s: float, target_cm: tuple[float, float] | None, speed_cap_cm_s: float,
                   robot_pose: Pose | None = None) -> bytes:
    """The command datagram (see the module docstring); floats rounded to 1 um / 0.1 mrad (~17 us)."""
    target = None if target_cm is None else [round(target_cm[0], 3), round(target_cm[1], 3)]
    pose = None
    if robot_pose is not None:
        x, y, h = robot_pose.x_cm, robot_pose.y_cm, robot_pose.heading_rad
        if math.isfinite(x) and math.isfinite(y) and math.isfinite(h):  # JSON has no NaN
            pose = [round(x, 3), round(y, 3), round(h, 4)]
    return json.dumps(
        {"v": PROTOCOL_VERSION, "seq": seq, "t_s": round(t_s, 4), "target_cm": target,
         "speed_cap_cm_s": round(speed_cap_cm_s, 3), "robot_pose": pose},
        separators=(",", ":"),
    ).encode()


def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _sequenced_message(data: bytes) -> dict | None:
    """A datagram's JSON object if it has a valid ``seq`` (a non-negative int), else None."""
    try:
        msg = json.loads(data.decode())
    except (UnicodeDecodeError, ValueError):
        return None
    if not isinstance(msg, dict):
        return None
    seq = msg.get("seq")
    if not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
        return None
    return msg


def decode_command(data: bytes) -> dict | None:
    """A command datagram as a dict with ``seq`` (int), ``target_cm`` (tuple or None), ``speed_cap_cm_s``
    (float >= 0), ``t_s`` and ``robot_pose`` (tuple or None); None if it is not a valid command."""
    msg = _sequenced_message(data)
    if msg is None:
        return None
    seq = msg["seq"]
    target = msg.get("target_cm")
    if target is not None:
        if not (isinstance(target, list) and len(target) == 2 and all(_finite(v) for v in target)):
            return None
        target = (float(target[0]), float(target[1]))
    cap = msg.get("speed_cap_cm_s", 0.0)
    if not _finite(cap):
        return None
    pose = msg.get("robot_pose")
    if pose is not None:
        pose = tuple(float(v) for v in pose) if (isinstance(pose, list) and len(pose) == 3
                                                 and all(_finite(v) for v in pose)) else None
    t = msg.get("t_s")
    return {"seq": seq, "t_s": float(t) if _finite(t) else None, "target_cm": target,
            "speed_cap_cm_s": max(0.0, float(cap)), "robot_pose": pose}


def encode_report(seq: int, pose: Pose, ack: int | None = None) -> bytes:
    msg = {"seq": seq, "x_cm": round(pose.x_cm, 3), "y_cm": round(pose.y_cm, 3),
           "heading_rad": round(pose.heading_rad, 4)}
    if ack is not None:
        msg["ack"] = ack
    return json.dumps(msg, separators=(",", ":")).encode()


def decode_report(data: bytes) -> tuple[int, Pose, int | None] | None:
    """An odometry report -> (seq, pose, ack); None if it is not a valid report."""
    msg = _sequenced_message(data)
    if msg is None:
        return None
    seq = msg["seq"]
    x, y, h = msg.get("x_cm"), msg.get("y_cm"), msg.get("heading_rad")
    if not (_finite(x) and _finite(y) and _finite(h)):
        return None
    ack = msg.get("ack")
    if not (isinstance(ack, int) and not isinstance(ack, bool)):
        ack = None
    return seq, Pose(float(x), float(y), float(h)), ack


class UdpRobotLink(LinkCapabilities):
    """controller.robot.link.RobotLink over UDP to ``address`` ("host:port" or (host, port)).

    ``send`` clamps the target inside the walls and the cap to ``cfg.robot.speed_cap_cm_s`` (docs/method.md §7), sends
    one datagram and never blocks. ``poll`` reads the robot's reports (non-blocking); ``odometry`` is the
    newest. Counters: ``sent``, ``dropped`` (send buffer full), ``send_errors``, ``reports``,
    ``bad_datagrams``, ``foreign_datagrams``; ``last_error``; ``last_rtt_s`` (from acknowledged commands).
    """

    def __init__(self, address: str | tuple[str, int], cfg: TanksideConfig, *,
                 settings: HardwareSettings = DEFAULT, local_port: int = 0, clock=time.monotonic) -> None:
        host, port = parse_address(address) if isinstance(address, str) else (str(address[0]), int(address[1]))
        family, self.peer = resolve(host, port)
        self.address_text = f"{host}:{port}"
        rc = cfg.robot
        self._lim_x = cfg.tank.width_cm / 2 - rc.target_margin_cm
        self._lim_y = cfg.tank.height_cm / 2 - rc.target_margin_cm
        self._cap_max = rc.speed_cap_cm_s
        self._max_bytes = settings.max_datagram_bytes
        self._history = settings.sent_history
        self._clock = clock
        self._t0 = clock()
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sock.bind(("::" if family == socket.AF_INET6 else "0.0.0.0", int(local_port)))
        self.seq = 0
        self.sent = self.dropped = self.send_errors = 0
        self.reports = self.bad_datagrams = self.foreign_datagrams = 0
        self.last_error: str | None = None
        self.last_rtt_s: float | None = None
        self.odometry: OdometryReport | None = None
        self.camera_pose: Pose | None = None  # set by the world each step; goes out as robot_pose
        self.last_target_cm: tuple[float, float] | None = None
        self.last_cap_cm_s = 0.0
        self._sent_at: OrderedDict[int, float] = OrderedDict()
        self.closed = False

    @property
    def local_address(self) -> tuple:
        return self.sock.getsockname()

    tells_camera_pose = True

    # -- RobotLink ----------------------------------------------------------------------------------
    def send(self, target_cm: tuple[float, float] | None, speed_cap_cm_s: float) -> None:
        """Next target (None: hold still) and this step's speed cap; one datagram, never blocking."""
        if self.closed:
            return
        if target_cm is not None:
            tx, ty = float(target_cm[0]), float(target_cm[1])
            if math.isfinite(tx) and math.isfinite(ty):
                lx, ly = self._lim_x, self._lim_y
                target_cm = (lx if tx > lx else (-lx if tx < -lx else tx), ly if ty > ly else (-ly if ty < -ly else ty))
            else:
                target_cm = None  # a broken target never reaches the motors
        cap = float(speed_cap_cm_s)
        if not cap > 0.0:  # also NaN
            cap = 0.0
        elif cap > self._cap_max:
            cap = self._cap_max
        self.seq += 1
        now = self._clock()
        data = encode_command(self.seq, now - self._t0, target_cm, cap, self.camera_pose)
        self.last_target_cm, self.last_cap_cm_s = target_cm, cap
        try:
            self.sock.sendto(data, self.peer)
        except BlockingIOError:
            self.dropped += 1
            return
        except OSError as err:  # network down, host unreachable ...: counted, the loop goes on
            self.send_errors += 1
            self.last_error = f"{type(err).__name__}: {err}"
            return
        self.sent += 1
        sent_at = self._sent_at
        sent_at[self.seq] = now
        if len(sent_at) > self._history:
            sent_at.popitem(last=False)

    def poll(self) -> OdometryReport | None:
        """Read every report that has arrived (non-blocking); returns the newest odometry (or None)."""
        if self.closed:
            return self.odometry
        sock = self.sock
        peer_host, peer_port = self.peer[0], self.peer[1]
        while True:
            try:
                data, addr = sock.recvfrom(self._max_bytes + 1)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as err:  # e.g. ICMP port unreachable surfacing as ECONNREFUSED
                self.last_error = f"{type(err).__name__}: {err}"
                break
            if addr[0] != peer_host or addr[1] != peer_port:
                self.foreign_datagrams += 1
                continue
            rep = decode_report(data) if len(data) <= self._max_bytes else None
            if rep is None:
                self.bad_datagrams += 1
                continue
            seq, pose, ack = rep
            now = self._clock()
            if ack is not None:
                t_sent = self._sent_at.get(ack)
                if t_sent is not None:
                    self.last_rtt_s = now - t_sent
            if self.odometry is not None and seq <= self.odometry.seq:
                continue  # stale or duplicated
            self.reports += 1
            self.odometry = OdometryReport(seq, pose, now, ack)
        return self.odometry

    def report_age_s(self) -> float | None:
        """How long ago (s, on the link's clock) the last odometry report arrived; None before the first."""
        odo = self.odometry
        return None if odo is None else self._clock() - odo.received_s

    def fresh_odometry(self, max_age_s: float) -> Pose | None:
        """The newest odometry pose if it arrived within ``max_age_s``, else None."""
        odo = self.odometry
        if odo is None or self._clock() - odo.received_s > max_age_s:
            return None
        return odo.pose

    def stats(self) -> dict:
        return {"robot_udp": self.address_text, "datagrams_sent": self.sent, "datagrams_dropped": self.dropped,
                "send_errors": self.send_errors, "odometry_reports": self.reports,
                "bad_datagrams": self.bad_datagrams, "foreign_datagrams": self.foreign_datagrams,
                "last_rtt_s": self.last_rtt_s, "last_error": self.last_error}

    def close(self) -> None:
        """Tell the robot to hold still (one last datagram) and release the socket."""
        if self.closed:
            return
        self.camera_pose = None
        self.send(None, 0.0)
        self.closed = True
        self.sock.close()
