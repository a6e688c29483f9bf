"""The UDP robot link on real sockets (127.0.0.1): datagrams, reports, never blocking; the robot emulator."""

from __future__ import annotations

import json
import math
import socket

import pytest

from controller.config import load_config
from controller.hardware.robot_emulator import RobotEmulator
from controller.hardware.robot_udp import (
    AddressError,
    UdpRobotLink,
    decode_command,
    encode_report,
    parse_address,
)


@pytest.fixture
def cfg():
    return load_config(None)


@pytest.fixture
def robot_socket():
    """The robot's end: a plain UDP socket on 127.0.0.1 with a receive timeout."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(2.0)
    yield s
    s.close()


def _addr(sock) -> str:
    host, port = sock.getsockname()
    return f"{host}:{port}"


def _recv(sock) -> dict:
    data, _ = sock.recvfrom(4096)
    return json.loads(data.decode())


def test_parse_address():
    assert parse_address("192.168.1.20:9000") == ("192.168.1.20", 9000)
    assert parse_address(" robot.local:1 ") == ("robot.local", 1)
    assert parse_address("[::1]:9000") == ("::1", 9000)
    assert parse_address("127.0.0.1:0", any_port=True) == ("127.0.0.1", 0)
    for bad, words in [("9000", "host:port"), (":9000", "no host"), ("h:x", "not a number"),
                       ("h:70000", "1..65535"), ("h:0", "1..65535"), ("[::1]9000", "[ipv6]:port")]:
        with pytest.raises(AddressError, match=words.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
            parse_address(bad)


def test_unknown_host_is_one_clear_error(cfg):
    with pytest.raises(AddressError, match="cannot resolve host 'no-such-robot.invalid'"):
        UdpRobotLink("no-such-robot.invalid:9000", cfg)


def test_commands_round_trip(cfg, robot_socket):
    link = UdpRobotLink(_addr(robot_socket), cfg)
    try:
        link.send((10.5, -3.25), 12.0)
        m = _recv(robot_socket)
        assert m["v"] == 1 and m["seq"] == 1
        assert m["target_cm"] == [10.5, -3.25] and m["speed_cap_cm_s"] == 12.0
        assert m["robot_pose"] is None and m["t_s"] >= 0.0

        # clamped as docs/method.md §7 says: target 5 cm inside the 100 x 100 cm walls (|x|, |y| <= 45), cap <= 35
        link.send((100.0, -47.0), 80.0)
        m = _recv(robot_socket)
        assert m["seq"] == 2 and m["target_cm"] == [45.0, -45.0] and m["speed_cap_cm_s"] == 35.0

        # hold still; a NaN target or cap never reaches the motors
        link.send(None, 8.0)
        m = _recv(robot_socket)
        assert m["seq"] == 3 and m["target_cm"] is None and m["speed_cap_cm_s"] == 8.0
        link.send((math.nan, 1.0), math.nan)
        m = _recv(robot_socket)
        assert m["target_cm"] is None and m["speed_cap_cm_s"] == 0.0

        # the camera's pose of the replica goes along when the world sets it
        from controller.world import Pose

        link.camera_pose = Pose(4.1234, -2.0, 1.5708)
        link.send((0.0, 0.0), 5.0)
        raw, _ = robot_socket.recvfrom(4096)
        assert len(raw) < 200  # "one small datagram"
        m = json.loads(raw)
        assert m["robot_pose"] == [4.123, -2.0, 1.5708]
        # the robot side's decoder reads what the link writes
        d = decode_command(raw)
        assert d["seq"] == 5 and d["target_cm"] == (0.0, 0.0) and d["robot_pose"] == (4.123, -2.0, 1.5708)
        link.camera_pose = Pose(math.nan, 0.0, 0.0)  # never NaN on the wire (JSON has none)
        link.send((0.0, 0.0), 5.0)
        raw, _ = robot_socket.recvfrom(4096)
        assert b"NaN" not in raw and json.loads(raw)["robot_pose"] is None
        link.camera_pose = None
        assert link.sent == 6
    finally:
        link.close()
    # close: one last "hold still"; later sends are no-ops
    m = _recv(robot_socket)
    assert m["seq"] == 7 and m["target_cm"] is None and m["speed_cap_cm_s"] == 0.0
    link.send((1.0, 1.0), 5.0)
    robot_socket.settimeout(0.2)
    with pytest.raises(socket.timeout):
        robot_socket.recvfrom(4096)


def test_odometry_reports_back(cfg, robot_socket):
    link = UdpRobotLink(_addr(robot_socket), cfg)
    try:
        assert link.poll() is None  # nothing yet, and no waiting
        link.send((1.0, 2.0), 10.0)
        _, link_addr = robot_socket.recvfrom(4096)
        from controller.world import Pose

        robot_socket.sendto(encode_report(7, Pose(1.5, -2.25, 0.5), ack=1), link_addr)
        robot_socket.sendto(encode_report(6, Pose(9.0, 9.0, 0.0)), link_addr)  # older: ignored
        robot_socket.sendto(b"not json", link_addr)
        robot_socket.sendto(b'{"seq": 8, "x_cm": "a", "y_cm": 1, "heading_rad": 0}', link_addr)
        robot_socket.sendto(json.dumps({"seq": 9, "x_cm": float("nan"), "y_cm": 0, "heading_rad": 0}).encode(),
                            link_addr)
        stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        stranger.sendto(encode_report(99, Pose(0.0, 0.0, 0.0)), link_addr)
        stranger.close()
        import time

        deadline = time.monotonic() + 2.0
        while link.foreign_datagrams + link.bad_datagrams < 4 and time.monotonic() < deadline:
            link.poll()
            time.sleep(0.01)
        odo = link.odometry
        assert odo is not None and odo.seq == 7 and odo.ack == 1
        assert (odo.pose.x_cm, odo.pose.y_cm, odo.pose.heading_rad) == (1.5, -2.25, 0.5)
        assert link.reports == 1 and link.bad_datagrams == 3 and link.foreign_datagrams == 1
        assert link.last_rtt_s is not None and 0.0 <= link.last_rtt_s < 2.0
        assert link.fresh_odometry(60.0) == odo.pose
        assert link.fresh_odometry(-1.0) is None  # too old for any age limit below its own
    finally:
        link.close()


@pytest.mark.timeout(20)
def test_never_blocks_when_nobody_listens(cfg):
    # a port nobody listens on: bind one, note it, close it
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    link = UdpRobotLink(f"127.0.0.1:{port}", cfg)
    try:
        assert link.sock.getblocking() is False
        link.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1024)  # tiny: a full buffer must not block
        for k in range(20000):
            link.send((float(k % 40), 0.0), 10.0)
            link.poll()  # ICMP "port unreachable" must not raise either
        assert link.seq == 20000
        assert link.sent + link.dropped + link.send_errors == 20000
        assert link.odometry is None
    finally:
        link.close()  # also must not raise


def test_emulator_drives_the_robot_and_reports(cfg):
    em = RobotEmulator(cfg, resolution_px=128, seed=1)
    link = UdpRobotLink(em.address_text, cfg)
    try:
        em.step()
        r = em.robot
        start = (r.x_cm, r.y_cm)
        target = (start[0] + 20.0, start[1] + 10.0)
        d0 = math.hypot(target[0] - start[0], target[1] - start[1])
        for _ in range(125):  # 5 s at 25 Hz
            link.send(target, 10.0)
            em.step()
            link.poll()
        d1 = math.hypot(target[0] - r.x_cm, target[1] - r.y_cm)
        # it drove there: up to 2 s turning towards the target at the calibrated 1 rad/s per rad (docs/robot.md),
        # then 22.4 cm at <= 10 cm/s, ~2.5 s
        assert d1 < 0.2 * d0, (d0, d1)
        assert max(c[3] for c in em.commands) == 10.0 and len(em.commands) == 125
        odo = link.poll()
        assert odo is not None and math.hypot(odo.pose.x_cm - r.x_cm, odo.pose.y_cm - r.y_cm) < 1.0
        assert link.last_rtt_s is not None

        # a replayed (stale) datagram from the same sender (a lower seq than the last) is ignored
        before = em.stale_datagrams
        link.sock.sendto(json.dumps({"v": 1, "seq": 3, "t_s": 0.0, "target_cm": [0, 0],
                                     "speed_cap_cm_s": 30.0, "robot_pose": None}).encode(), em.address)
        em.step()
        assert em.stale_datagrams == before + 1
        assert em.world.robot.target_cm != (0.0, 0.0)

        # the watchdog: commands stop (the controller is gone) -> the robot holds still by itself
        rb = em.robot  # a target straight ahead (within the tank), so that it drives at once
        ahead = (max(-40.0, min(40.0, rb.x_cm + 20.0 * math.cos(rb.heading_rad))),
                 max(-40.0, min(40.0, rb.y_cm + 20.0 * math.sin(rb.heading_rad))))
        link.send(ahead, 20.0)
        for _ in range(5):  # within the watchdog's 0.5 s the last command holds: it drives
            em.step()
        assert em.robot.target_cm is not None and em.watchdog_stops == 0
        for _ in range(5):
            em.step()
        assert em.robot.speed_cm_s > 1.0 and em.watchdog_stops == 0
        n_wd = int(round(0.5 / cfg.dt_s))  # HardwareSettings.robot_watchdog_s = 0.5 s
        for _ in range(n_wd + 25):
            em.step()
        assert em.watchdog_stops == 1 and em.robot.target_cm is None
        assert abs(em.robot.speed_cm_s) < 0.05
    finally:
        link.close()
        em.close()


@pytest.mark.timeout(30)
def test_emulator_in_real_time_is_a_live_camera(cfg):
    em = RobotEmulator(cfg, resolution_px=128, seed=2)
    try:
        em.start(speed=4.0)
        cam = em.camera(lockstep=False, timeout_s=1.0)
        frames = [cam.read() for _ in range(10)]
        assert all(f is not None and f.image.shape == (128, 128) for f in frames)
        idx = [f.index for f in frames]
        assert idx == sorted(set(idx))  # each frame once, newest first: never an old one again
        assert all(b.t_s > a.t_s for a, b in zip(frames, frames[1:]))
        em.fail_camera()
        assert cam.read(timeout_s=0.3) is None or cam.read(timeout_s=0.3) is None
        assert cam.status.startswith("failed") and "emulated failure" in cam.status
        assert cam.read() is None  # stays failed
    finally:
        em.close()
