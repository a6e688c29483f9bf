"""Several tanks on one real service: tank records (create, 409 on a name that exists, 422 on corners that
are not four / not convex / not clockwise), two simulated tanks running trials at once with their own
live streams and prompts, one trial per tank at a time, never one trial (or fish) on two tanks, the
emergency stop, and the camera picture of a simulated tank tracked through its rendered camera."""

from __future__ import annotations

import json
import time

import pytest
from websockets.sync.client import connect

from server.client import ClientError
from tests.support import http
from tests.support.server_process import ServerProcess, fast_config, free_port, unique, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

GOOD_CORNERS = "10,10;500,12;498,500;8,498"


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("tanks")
    cfg = fast_config(tmp, acclimatisation_s=1.0, trial_duration_s=8.0)
    with ServerProcess(tmp / "data", config=cfg, speed=20.0) as s:
        yield s


@pytest.fixture
def c(srv):
    with srv.client() as client:
        yield client


def err(fn, *a, **kw) -> tuple[int, str]:
    with pytest.raises(ClientError) as e:
        fn(*a, **kw)
    return e.value.status, e.value.detail


def queued(c, n: int, duration_s: float = 8.0) -> list[dict]:
    fs = [c.register_fish(unique("fish"), arrived_on="2000-01-01") for _ in range(n)]
    e = c.create_experiment(unique("exp"), "fixed", trial_duration_s=duration_s)
    return c.queue_batch(e["id"], fish_ids=[f["id"] for f in fs])


def ensure_tank(c, name: str, **fields) -> dict:
    have = {t["name"] for t in c.tanks()}
    return c.get(f"/api/tanks/{name}") if name in have else c.create_tank(name, **fields)


def test_the_default_tank_is_made_by_serve_and_a_name_that_exists_is_409(c):
    tanks = {t["name"]: t for t in c.tanks()}
    assert tanks["default"]["default"] and tanks["default"]["kind"] == "sim"
    ensure_tank(c, "b", kind="sim-manual")
    status, detail = err(c.create_tank, "b", kind="sim")
    assert status == 409 and "exists" in detail
    status, _ = err(c.post, "/api/tanks/default", {})  # no such route method: not a tank change
    assert status in (404, 405)
    status, detail = err(c.request, "DELETE", "/api/tanks/default")
    assert status == 409 and "default" in detail


@pytest.mark.parametrize("corners, says", [
    ("1,2;3,4;5,6", "exactly four"),
    ("10,10;500,12;498,500;300,300", "convex"),
    ("10,10;8,498;498,500;500,12", "counter-clockwise"),
])
def test_corners_that_cannot_be_a_tank_are_refused_with_the_reason(c, corners, says):
    status, detail = err(c.create_tank, unique("bad"), kind="real", camera="0", robot_udp="127.0.0.1:9000",
                         corners=corners)
    assert status == 422 and says in detail, detail
    ensure_tank(c, "cal", kind="sim")
    status, detail = err(c.request, "PATCH", "/api/tanks/cal", json={"corners": corners})
    assert status == 422 and says in detail, detail
    assert c.get("/api/tanks/cal")["corners"] is None  # nothing stored


def test_two_tanks_run_at_once_each_with_its_own_stream_and_prompts(srv, c):
    ensure_tank(c, "b", kind="sim-manual")  # its prompts wait for the API: it stays running
    t1, t2, t3 = queued(c, 3)
    hello_b = []
    with connect(srv.ws_url + "?tank=b", open_timeout=10) as ws_b:
        hello_b.append(json.loads(ws_b.recv(timeout=10)))
        assert c.start(t1["id"], tank="b")["tank"] == "b"
        second = c.start(t2["id"])
        assert second["tank"] == "default" and second["status"] == "running"  # no tank named: the default
        assert c.trial(t1["id"])["status"] == "running"  # both at once
        # one trial at a time per tank; a running trial cannot start anywhere else
        status, detail = err(c.start, t3["id"], tank="b")
        assert status == 409 and "running on tank b" in detail
        status, detail = err(c.start, t1["id"], tank="default")
        assert status == 409 and "running" in detail
        status, _ = err(c.start, t3["id"], tank="nope")
        assert status == 404 and c.trial(t3["id"])["status"] == "queued"
        overview = wait_for(lambda: (o := {t["name"]: t["live"] for t in c.tanks()})["b"]["prompts_waiting"] and o,
                            15, "the door prompt on tank b")
        assert overview["b"]["state"] == "running" and overview["b"]["trial_id"] == t1["id"]
        assert overview["default"]["trial_id"] in (t2["id"], None)  # the default tank may have ended already
        got = []
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and len([m for m in got if m.get("type") == "telemetry"]) < 10:
            got.append(json.loads(ws_b.recv(timeout=5)))
    assert hello_b[0]["live"]["tank_name"] == "b"
    tel = [m for m in got if m.get("type") == "telemetry"]
    assert tel and {m["trial_id"] for m in tel} == {t1["id"]}  # only tank b's trial on its stream
    assert any(m.get("type") == "prompt" and m["trial_id"] == t1["id"] for m in got) or \
        c.get("/api/live", tank="b")["pending_prompts"]
    # the prompt is acknowledged on its tank; the default tank's simulated trial has ended by itself
    c.acknowledge(t1["id"], "door_opened")
    assert c.wait(t2["id"], timeout_s=30)["status"] == "completed"
    c.start(t3["id"])  # the default tank is free again
    assert c.trial(t3["id"])["tank"] == "default"
    assert c.wait(t1["id"], timeout_s=30)["status"] == "completed"  # tank b's trial went on after the ack
    assert c.wait(t3["id"], timeout_s=30)["status"] == "completed"


def test_the_emergency_stop_ends_the_running_trial_as_stopped(c):
    ensure_tank(c, "b", kind="sim-manual")
    (t,) = queued(c, 1)
    c.start(t["id"], tank="b")
    wait_for(lambda: c.trial(t["id"])["events"], 10, "the trial's first events")
    answer = c.estop("b")
    assert answer["trial_id"] == t["id"] and answer["tank"] == "b"
    done = c.trial(t["id"])
    assert done["status"] == "stopped" and "emergency stop" in done["end_reason"]
    assert c.estop("b")["trial_id"] is None  # nothing running: still answered
    status, _ = err(c.estop, "nope")
    assert status == 404


def test_a_simulated_tank_tracked_by_its_camera_shows_its_picture_and_calibration(srv, c):
    ensure_tank(c, "cam", kind="sim-manual", tracking="camera", config={"camera": {"resolution_px": 256}})
    r = http.get(srv.url + "/api/tanks/cam/snapshot.jpg", timeout=20)  # between trials: the rendered camera
    assert r.status_code == 200 and r.content[:2] == b"\xff\xd8" and r.headers["x-camera-width"] == "256"
    r = http.get(srv.url + "/api/tanks/cam/camera.jpg", timeout=5)
    assert r.status_code == 404 and "no trial is running" in r.json()["detail"]
    (t,) = queued(c, 1)
    c.start(t["id"], tank="cam")
    try:
        pic = wait_for(lambda: (x := http.get(srv.url + "/api/tanks/cam/camera.jpg", timeout=5)).status_code == 200
                       and x, 15, "the camera picture")
        assert pic.content[:2] == b"\xff\xd8" and pic.headers["x-camera-width"] == "256"
        live = wait_for(lambda: (x := c.get("/api/live", tank="cam"))["health"] and x, 10, "the tank's health")
        cal = live["calibration"]
        assert len(cal["corners_px"]) == 4 and len(cal["cm_to_px"]) == 9
        tracking = live["health"]["tracking"]
        assert tracking["frames"] > 0 and "poor" in tracking and live["health"]["link"] is None
        status, detail = err(c.get, "/api/tanks/cam/snapshot.jpg")
        assert status == 409 and "between trials" in detail
    finally:
        c.abort(t["id"])


def test_a_camera_that_does_not_open_refuses_the_start_with_the_reason_and_the_trial_stays_queued(c):
    dead = f"http://127.0.0.1:{free_port()}/stream.mjpg"  # nothing listens there
    ensure_tank(c, "deadcam", kind="real", camera=dead, corners=GOOD_CORNERS, robot_udp="127.0.0.1:9")
    (t,) = queued(c, 1)
    status, detail = err(c.start, t["id"], tank="deadcam")
    assert status == 409 and "camera" in detail and "\n" not in detail, detail
    assert c.trial(t["id"])["status"] == "queued" and c.get("/api/tanks/deadcam")["live"]["state"] == "idle"
    status, detail = err(c.get, "/api/tanks/deadcam/snapshot.jpg")
    assert status == 409 and dead in detail
    c.abort(t["id"])
