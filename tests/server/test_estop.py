"""The emergency stop against the robot emulator: a real tank registered through the API (the emulator's
MJPEG camera, corners and UDP robot), a trial running in real time, POST /api/tanks/{name}/estop while
the robot moves: the emulator's robot is still within 0.5 s of the request and the trial ends as stopped;
the robot link's state is reported on the tank's live state."""

from __future__ import annotations

import math
import threading
import time

import cv2
import pytest

from controller.config import load_config
from controller.hardware.robot_emulator import RobotEmulator
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

RES = 384
PROTOCOL = {"acclimatisation_s": 30.0, "trial_duration_s": 30.0}  # the robot mills in front of the box


@pytest.fixture
def emulator(tmp_path):
    cfg = load_config(fast_config(tmp_path, **PROTOCOL))
    em = RobotEmulator(cfg, resolution_px=RES, seed=5)
    # a tank registered through the API names its background in the data folder's backgrounds/, relative
    # (server/tank/paths.py: an absolute path in a request is refused), so the picture is put there
    folder = tmp_path / "data" / "backgrounds"
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / "empty.png"), em.empty_frame())
    bg = "backgrounds/empty.png"
    em.start(1.0)
    url = em.serve_mjpeg("127.0.0.1:0")
    try:
        yield em, url, bg
    finally:
        em.close()


def robot_speed_cm_s(em, dt_s: float = 0.1) -> float:
    r = em.robot
    x0, y0 = r.x_cm, r.y_cm
    time.sleep(dt_s)
    return math.hypot(r.x_cm - x0, r.y_cm - y0) / dt_s


def test_the_emergency_stop_holds_the_emulators_robot_within_half_a_second(emulator, tmp_path):
    em, url, bg = emulator
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path, **PROTOCOL), tank="sim") as srv, \
            srv.client() as c:
        tank = c.create_tank("rig", kind="real", camera=url, corners=em.tank_corners_text(),
                             robot_udp=em.address_text, background=bg)
        assert tank["kind"] == "real"
        fish = c.register_fish("estop-1", arrived_on="2000-01-01")
        exp = c.create_experiment("estop", "fixed", trial_duration_s=30.0)
        tid = c.queue_trial(exp["id"], fish_id=fish["id"])["id"]
        assert c.start(tid, tank="rig")["tank"] == "rig"
        wait_for(lambda: robot_speed_cm_s(em) > 2.0, 20, "the robot milling")
        link = wait_for(lambda: (c.get("/api/live", tank="rig")["health"] or {}).get("link"), 10, "the link's state")
        assert link["address"] == em.address_text and link["datagrams_sent"] > 0
        assert "connected" in link and "last_report_age_s" in link
        pic = wait_for(lambda: (x := http.get(srv.url + "/api/tanks/rig/camera.jpg", timeout=5)).status_code == 200
                       and x, 10, "the real camera's picture")
        assert pic.content[:2] == b"\xff\xd8" and pic.headers["x-camera-width"] == str(RES)
        t0 = time.monotonic()
        answer = {}
        th = threading.Thread(target=lambda: answer.update(c.estop("rig")))
        th.start()
        time.sleep(max(0.0, t0 + 0.5 - time.monotonic()))
        speeds = [robot_speed_cm_s(em, 0.1) for _ in range(3)]  # 0.5 to 0.8 s after the request
        th.join(20)
        assert max(speeds) < 0.5, speeds
        assert answer["trial_id"] == tid and answer["robot_hold_sent"]
        done = c.trial(tid)
        assert done["status"] == "stopped" and "emergency stop" in done["end_reason"], done["end_reason"]
        held = [cmd for cmd in em.commands if cmd[2] is None]
        assert held, "no stop-and-hold datagram reached the emulator"
        # the robot stays still after the trial ended (the link's last datagram is a hold too)
        time.sleep(0.3)
        assert robot_speed_cm_s(em, 0.2) < 0.5
        r = http.get(srv.url + "/api/tanks/rig/camera.jpg", timeout=5)
        assert r.status_code == 404  # no trial is running any more
        # with no trial running the service itself sends the robot "stop and hold"
        before = len(em.commands)
        again = c.estop("rig")
        assert again["trial_id"] is None and again["robot_hold_sent"]
        wait_for(lambda: len(em.commands) > before and em.commands[-1][2] is None, 5, "the service's own hold datagram")
