"""`tankside serve --tank real` end to end: the real-tank path of the service (controller.hardware.real_trial
in the trial worker) against the robot emulator in real time, as on a rehearsal without hardware.

The emulator (controller.hardware.robot_emulator) runs in this test process: a simulated robot listening
on UDP 127.0.0.1 and a camera rendered over the emulated tank, served as MJPEG over HTTP on 127.0.0.1.
A real `tankside serve --tank real --camera <mjpeg url> --tank-corners ... --robot-udp ... --background
<png>` process runs the trial; the test plays the experimenter: it does what a prompt asks in the
emulated tank (its hands) and acknowledges it through the API, as a person at a real tank does.
"""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import cv2
import pytest

from controller.config import load_config
from controller.hardware.robot_emulator import RobotEmulator
from controller.tracks import read_track
from server.client import ClientError
from tests.support.server_process import ServerProcess, fast_config, free_port

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

RES = 512  # camera frame size (px): small, so that rendering, MJPEG and tracking stay cheap in a test
PROTOCOL = {"acclimatisation_s": 1.0, "trial_duration_s": 6.0, "lid_prompt_after_s": 0.5,
            "box_prompt_after_s": 0.5, "max_emergence_s": 30.0, "experimenter_reaction_s": 0.5}
TRIAL_S = 6.0


def real_tank_args(camera: str, corners: str, robot: str, background) -> tuple[str, ...]:
    return ("--camera", camera, "--tank-corners", corners, "--robot-udp", robot, "--background", str(background))


@pytest.fixture
def emulator(tmp_path):
    cfg = load_config(fast_config(tmp_path, **PROTOCOL))
    em = RobotEmulator(cfg, resolution_px=RES, seed=3)
    bg = tmp_path / "empty.png"
    cv2.imwrite(str(bg), em.empty_frame())  # the background photograph, box in place, no animals
    em.start(1.0)  # real time: the service's trial is paced at 25 Hz
    url = em.serve_mjpeg("127.0.0.1:0")
    try:
        yield em, url, bg
    finally:
        em.close()


def collect_live(srv, into: list, stop: threading.Event) -> threading.Thread:
    """Read /ws/live in a thread until ``stop`` (messages appended to ``into``); returns once the stream
    has given its first message, so that nothing the trial sends after that is missed (a prompt goes out
    once: a reader still connecting when the door fell due, as in a loaded run, never saw it)."""
    connected = threading.Event()

    def read() -> None:
        try:
            with srv.client() as c:
                while not stop.is_set():
                    for msg in c.stream(timeout_s=60.0):  # one connection: a reconnection's gap loses messages
                        into.append(msg)
                        connected.set()
                        if stop.is_set():
                            return
        except Exception:
            if not stop.is_set():  # the stream ending with the service, after the test, is no error
                raise

    t = threading.Thread(target=read, daemon=True, name="live-reader")
    t.start()
    assert connected.wait(20), "/ws/live gave no message within 20 s"
    return t


def test_a_trial_on_the_real_tank_through_the_service(emulator, tmp_path):
    em, url, bg = emulator
    config = fast_config(tmp_path, **PROTOCOL)
    args = real_tank_args(url, em.tank_corners_text(), em.address_text, bg)
    hands = {"door_opened": em.open_door, "lid_removed": em.remove_lid, "box_removed": em.remove_box}
    live: list[dict] = []
    stop_live = threading.Event()
    with ServerProcess(tmp_path / "data", config=config, tank="real", extra_args=args) as srv, srv.client() as c:
        state = c.live()
        assert state["tank"] == "real" and state["sim_speed"] == 1.0  # the real tank runs in real time
        reader = collect_live(srv, live, stop_live)
        fish = c.register_fish("real-1", arrived_on="2000-01-01")
        exp = c.create_experiment("real-tank", "fixed", trial_duration_s=TRIAL_S)
        trial = c.queue_trial(exp["id"], fish_id=fish["id"])
        assert trial["mode"] == "competent"
        tid = trial["id"]
        c.start(tid)
        assert c.trial(tid)["status"] == "running"
        sent_before = len(em.commands)
        # the experimenter: each prompt is done in the tank (the emulator) and acknowledged through the API
        done: list[str] = []
        deadline = time.monotonic() + 30.0
        while time.monotonic() < deadline:
            t = c.trial(tid)
            if t["status"] != "running":
                break
            for p in c.live()["pending_prompts"]:
                if p["kind"] not in done:
                    hands[p["kind"]]()
                    c.acknowledge(tid, p["kind"])
                    done.append(p["kind"])
            time.sleep(0.1)
        if c.trial(tid)["status"] == "running":  # e.g. the fish stayed in the box: stopping must work
            c.stop(tid)
        ended = c.wait(tid, timeout_s=15)
        stop_live.set()
        reader.join(5)
        assert done[:1] == ["door_opened"], done
        assert ended["status"] in ("completed", "stopped"), (ended["status"], ended["end_reason"], srv.log_tail())
        assert ended["summary"] is not None and ended["track_available"]
        kinds = [(e["type"], e["text"]) for e in ended["events"]]
        assert ("ack", "door_opened") in kinds, kinds
        # the robot was commanded over UDP by the service's worker (one datagram per control step)
        assert len(em.commands) - sent_before > 25, len(em.commands)
        assert any(cmd[2] is not None for cmd in em.commands)  # targets, not only "hold still"
        path = c.download_track(tid, tmp_path / "real.hdf5")
    track = read_track(path)
    assert track.params["world"] == "real" and track.params["robot_udp"] == em.address_text
    assert track.params["camera"] == url and track.params.get("tank") == "real"
    hw = track.params["hardware"]
    assert hw["frames"] > 50 and hw["datagrams_sent"] > 50, hw
    s = ended["summary"]
    if ended["status"] == "completed":
        assert s["left_start_box_s"] is not None and s["duration_s"] == pytest.approx(TRIAL_S, abs=0.05)
    # the tracked poses are in the file (the camera is the source of truth; no simulated truth)
    import numpy as np

    fish_xy = np.asarray(track.fish[0].positions, dtype=float)
    assert np.isfinite(fish_xy).all(axis=1).mean() > 0.8
    # telemetry of this trial arrived on /ws/live, with tracked poses
    tel = [m for m in live if m.get("type") == "telemetry" and m.get("trial_id") == tid]
    assert len(tel) > 25, [m.get("type") for m in live][:20]
    assert any(m["fish"] and m["fish"][0] is not None and m["robot"] is not None for m in tel)
    assert any(m.get("type") == "prompt" and m.get("kind") == "door_opened" for m in live)


def test_a_camera_that_does_not_open_refuses_the_start_and_the_trial_stays_queued(emulator, tmp_path):
    em, _, bg = emulator
    dead = f"http://127.0.0.1:{free_port()}/stream.mjpg"  # nothing listens there
    args = real_tank_args(dead, em.tank_corners_text(), em.address_text, bg)
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path, **PROTOCOL), tank="real",
                       extra_args=args) as srv, srv.client() as c:
        fish = c.register_fish("real-2", arrived_on="2000-01-01")
        exp = c.create_experiment("no-camera", "fixed", trial_duration_s=TRIAL_S)
        tid = c.queue_trial(exp["id"], fish_id=fish["id"])["id"]
        with pytest.raises(ClientError) as e:
            c.start(tid)
        assert e.value.status == 409 and "--camera" in e.value.detail and "\n" not in e.value.detail
        assert c.trial(tid)["status"] == "queued"


CORNERS = "0,0;100,0;100,100;0,100"


@pytest.mark.parametrize("args, says", [
    ((), "--camera (TANKSIDE_CAMERA), --tank-corners (TANKSIDE_TANK_CORNERS), --robot-udp (TANKSIDE_ROBOT_UDP)"),
    (("--camera", "0", "--tank-corners", "0,0;0,100;100,100;100,0", "--robot-udp", "127.0.0.1:9000"),
     "clockwise"),
])
def test_bad_real_tank_settings_refuse_to_start_in_one_line(tmp_path, args, says):
    cmd = [sys.executable, "-m", "server.cli", "serve", "--tank", "real", "--port", str(free_port()),
           "--data", str(tmp_path / "data"), "--no-viewer", *args]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=tmp_path,
                       env={"PATH": "/usr/bin:/bin"})
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and says in lines[0], r.stderr
    assert not (tmp_path / "data" / "tankside.sqlite").exists()  # nothing started


@pytest.mark.parametrize("values, says", [
    ({"camera": "0", "tank_corners": "1,2;3,4", "robot_udp": "127.0.0.1:9000"}, "exactly four points"),
    ({"camera": "0", "tank_corners": CORNERS, "robot_udp": "127.0.0.1"}, "host:port"),
    ({"camera": "0", "tank_corners": CORNERS, "robot_udp": "no-such-host.invalid:9000"}, "cannot resolve"),
    ({"camera": "no-such-video.mp4", "tank_corners": CORNERS, "robot_udp": "127.0.0.1:9000"}, "--camera"),
    ({"camera": "0", "tank_corners": CORNERS, "robot_udp": "127.0.0.1:9000", "background": "no-such.png"},
     "--background"),
])
def test_bad_real_tank_settings_name_what_to_fix(tmp_path, values, says):
    from server.settings import Settings, SettingsError

    with pytest.raises(SettingsError) as e:
        Settings.build(tank="real", data_dir=tmp_path, **values).check()
    assert says in str(e.value) and "\n" not in str(e.value)


def test_real_tank_settings_from_the_environment(tmp_path, monkeypatch):
    from server.settings import Settings, SettingsError

    env = {"TANKSIDE_TANK": "real", "TANKSIDE_CAMERA": "http://127.0.0.1:1/stream.mjpg",
           "TANKSIDE_TANK_CORNERS": "10,10;500,12;498,500;8,498", "TANKSIDE_ROBOT_UDP": "127.0.0.1:9000",
           "TANKSIDE_DATA": str(tmp_path / "data"), "TANKSIDE_DB": f"sqlite:///{tmp_path / 'x.sqlite'}"}
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    s = Settings.from_env().check()
    assert (s.camera, s.tank_corners, s.robot_udp, s.background) == (
        env["TANKSIDE_CAMERA"], env["TANKSIDE_TANK_CORNERS"], "127.0.0.1:9000", None)
    assert s.data_dir == tmp_path / "data" and s.database_url == env["TANKSIDE_DB"]  # the two named variables
    assert Settings.build(camera="1").camera == "1"  # a value given in code (an option) beats the environment
    monkeypatch.setenv("TANKSIDE_ROBOT_UDP", "")  # empty: unset
    with pytest.raises(SettingsError, match="--robot-udp"):
        Settings.from_env().check()
