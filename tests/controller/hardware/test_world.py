"""RealTankWorld end to end: trials through TrialRun fed by a video file, by the robot emulator (lockstep,
and in real time through its MJPEG camera stream), a camera that fails mid-trial, and bad set-ups."""

from __future__ import annotations

import json
import math
import socket
import threading
import time

import cv2
import numpy as np
import pytest

from controller.analysis.summary import summarise
from controller.config import load_config
from controller.experimenter import ManualExperimenter
from controller.hardware import HardwareError, RealTankWorld, UdpRobotLink, real_trial, trial_on_world
from controller.hardware.robot_emulator import RobotEmulator
from controller.trial_log import Stage
from controller.sim.camera import DrawnBox, CameraRenderer, DrawnBody
from controller.tracking.calibration import Calibration
from controller.tracks import read_track

RES = 512
FPS = 25.0

# Short protocol: 2 s of acclimatisation, lid and box prompts 1 s apart, a 12 s trial.
SHORT = {"protocol": {"acclimatisation_s": 2.0, "trial_duration_s": 12.0, "lid_prompt_after_s": 1.0,
                      "box_prompt_after_s": 1.0, "max_emergence_s": 60.0}}


@pytest.fixture(scope="module")
def cfg():
    return load_config(None, SHORT)


# -- a scripted scene, rendered into a video file ---------------------------------------------------------
T_EXIT = 4.0  # the fish starts to leave the start box (corner at (-50, -50), hypotenuse through (-40.5, -40.5))
FISH_SPEED = 10.0
BOX_START = (-45.0, -45.0)
CIRCLE_R = 28.0


def fish_pose(t: float) -> tuple[float, float, float]:
    """In the box until T_EXIT (a slow 1 cm circle), then out along the door normal at 10 cm/s to the
    circle of radius 28 cm round the tank centre, then counter-clockwise along it at 8 cm/s."""
    if t < T_EXIT:
        a = 2.0 * t
        return (BOX_START[0] + math.cos(a), BOX_START[1] + math.sin(a), a + math.pi / 2)
    leg = math.hypot(BOX_START[0], BOX_START[1]) - CIRCLE_R  # 35.6 cm along the diagonal
    s = (t - T_EXIT) * FISH_SPEED
    if s < leg:
        u = s / math.hypot(*BOX_START)
        return (BOX_START[0] * (1 - u), BOX_START[1] * (1 - u), math.pi / 4)
    a0 = math.atan2(BOX_START[1], BOX_START[0])
    a = a0 + (s - leg) * 0.8 / CIRCLE_R
    return (CIRCLE_R * math.cos(a), CIRCLE_R * math.sin(a), a + math.pi / 2)


def robot_pose(t: float) -> tuple[float, float, float]:
    """A circle of 6 cm radius round (10, 10) at 8 cm/s: never nearer than 8 cm to the fish's path."""
    a = t * 8.0 / 6.0
    return (10.0 + 6.0 * math.cos(a), 10.0 + 6.0 * math.sin(a), a + math.pi / 2)


def write_video(path, cfg, seconds: float) -> CameraRenderer:
    ren = CameraRenderer(cfg.camera, cfg.tank, resolution_px=RES, seed=5)
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), FPS, (RES, RES), isColor=False)
    assert w.isOpened()
    for k in range(int(round(seconds * FPS))):
        t = k / FPS
        fx, fy, fh = fish_pose(t)
        rx, ry, rh = robot_pose(t)
        box = DrawnBox(present=t < 5.0, lid=t < 4.0, door_open=t >= 2.5)
        w.write(ren.render([DrawnBody(fx, fy, fh, 3.0), DrawnBody(rx, ry, rh, cfg.robot.body_length_cm, "robot")], box))
    w.release()
    return ren


@pytest.fixture(scope="module")
def video(tmp_path_factory, cfg):
    d = tmp_path_factory.mktemp("video")
    path = d / "tank.avi"
    ren = write_video(path, cfg, 20.0)
    corners = ";".join(f"{x:.2f},{y:.2f}" for x, y in ren.tank_corners_px())
    return path, corners


@pytest.fixture
def robot_socket():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.setblocking(False)
    yield s
    s.close()


def drain(sock) -> list[dict]:
    out = []
    while True:
        try:
            data, _ = sock.recvfrom(4096)
        except BlockingIOError:
            return out
        out.append(json.loads(data))


def run_manually(run, hands=None, each_step=None):
    """Step the trial; the experimenter acknowledges each prompt as soon as it is shown (after doing it)."""
    recs = []
    while not run.done:
        for kind in list(run.pending_prompts):
            if hands is not None:
                hands[kind]()
            run.acknowledge(kind)
        recs.append(run.step())
        if each_step is not None:
            each_step(recs[-1])
    return recs, run.finish()


# -- the video file ------------------------------------------------------------------------------------------
def test_trial_from_a_video_file(cfg, video, robot_socket, tmp_path):
    path, corners = video
    host, port = robot_socket.getsockname()
    out = tmp_path / "trial.hdf5"
    run = real_trial(cfg, "competent", 3, out, camera=str(path), tank_corners=corners,
                     robot_udp=f"{host}:{port}", experimenter=ManualExperimenter())
    grams: list[tuple[int, dict]] = []
    recs, summary = run_manually(run, each_step=lambda r: grams.extend((r.step, g) for g in drain(robot_socket)))
    grams.extend((None, g) for g in drain(robot_socket))

    assert run.status == "completed"
    # the fish crosses the box's hypotenuse by half a body length 7.86 cm after leaving (-45, -45) at 10 cm/s
    # along the normal: (6.36 + 1.5) / 10 = 0.79 s after T_EXIT = 4.0 s
    assert summary["left_start_box_s"] == pytest.approx(T_EXIT + 0.79, abs=0.1)
    assert summary["duration_s"] == pytest.approx(12.0, abs=0.05)
    assert summary["mode"] == "competent"

    # tracked poses against the script (no truth on a real tank: the track has none)
    err_f, err_r = [], []
    for r in recs:
        fx, fy, _ = fish_pose(r.t_s)
        rx, ry, _ = robot_pose(r.t_s)
        assert r.truth_fish is None and r.truth_robot is None
        if r.fish[0] is not None:
            err_f.append(math.hypot(r.fish[0].x_cm - fx, r.fish[0].y_cm - fy))
        if r.robot is not None:
            err_r.append(math.hypot(r.robot.x_cm - rx, r.robot.y_cm - ry))
    assert len(err_f) >= 0.97 * len(recs) and len(err_r) >= 0.97 * len(recs)
    assert np.median(err_f) < 0.3 and np.median(err_r) < 0.3, (np.median(err_f), np.median(err_r))

    # one datagram per step, in order, with the camera's pose of the replica; then the closing stop
    assert [g["seq"] for _, g in grams] == list(range(1, len(recs) + 2))
    assert grams[-1][1]["target_cm"] is None and grams[-1][1]["speed_cap_cm_s"] == 0.0
    for step, g in grams[:-1]:
        assert g["v"] == 1
        if g["target_cm"] is not None:
            assert max(abs(v) for v in g["target_cm"]) <= 45.0 + 1e-9
        if g["robot_pose"] is not None:
            t = (g["seq"] - 1) / FPS
            rx, ry, _ = robot_pose(t)
            assert math.hypot(g["robot_pose"][0] - rx, g["robot_pose"][1] - ry) < 1.0
    assert sum(g["target_cm"] is not None for _, g in grams) > 0.9 * len(recs)

    # the track file reads back and analyses to the same numbers; it tells where it came from
    tr = read_track(out)
    assert tr.n_steps == len(recs)
    assert tr.truth is None  # a real tank knows only what the camera sees
    again = summarise(tr, cfg)
    assert again["left_start_box_s"] == summary["left_start_box_s"]
    assert tr.params["world"] == "real" and tr.params["camera"] == str(path)
    hw = tr.params["hardware"]
    assert hw["frames"] == len(recs) and hw["frames_lost"] == 0 and hw["datagrams_sent"] == len(recs)


def test_video_that_ends_mid_trial_holds_the_robot_still(cfg, tmp_path, robot_socket):
    path = tmp_path / "short.avi"
    ren = write_video(path, cfg, 10.0)  # the trial needs ~16.8 s
    corners = ";".join(f"{x:.2f},{y:.2f}" for x, y in ren.tank_corners_px())
    host, port = robot_socket.getsockname()
    out = tmp_path / "trial.hdf5"
    run = real_trial(cfg, "competent", 3, out, camera=str(path), tank_corners=corners,
                     robot_udp=f"{host}:{port}", experimenter=ManualExperimenter())
    grams = []
    recs, summary = run_manually(run, each_step=lambda r: grams.extend(drain(robot_socket)))
    grams.extend(drain(robot_socket))
    n_video = 250
    assert run.status == "completed"  # the trial runs its course; its data after the camera ended are lost
    assert all(r.quality > 0 for r in recs[:n_video])
    lost = recs[n_video:]
    assert len(lost) > 100
    assert all(r.quality == 0.0 and r.fish == [None] and r.robot is None for r in lost)
    assert all(r.target_cm is None for r in lost)
    assert all(g["target_cm"] is None for g in grams[n_video:])  # what the robot was told: hold still
    assert any(g["target_cm"] is not None for g in grams[:n_video])
    cam = [e for e in run.events if e.type == "camera"]
    assert len(cam) == 1 and cam[0].t_s == pytest.approx(n_video * cfg.dt_s) and "ended" in cam[0].text
    tr = read_track(out)
    q = tr.tankside["quality"]
    assert int(np.sum(q == 0.0)) == len(lost)
    assert np.all(np.isnan(tr.fish[0].positions[n_video:]))
    hw = tr.params["hardware"]
    assert hw["frames_lost"] == len(lost) and hw["first_lost_t_s"] == pytest.approx(n_video * cfg.dt_s)
    assert hw["camera_status"] == "ended"
    assert any(e.type == "camera" for e in tr.events)


# -- the robot emulator ---------------------------------------------------------------------------------------
def emulated(cfg, seed=3):
    em = RobotEmulator(cfg, resolution_px=RES, seed=seed)
    cal = Calibration.from_text(em.tank_corners_text(), cfg.tank.width_cm, cfg.tank.height_cm)
    link = UdpRobotLink(em.address_text, cfg)
    world = RealTankWorld(cfg, em.camera(), cal, link, background=em.empty_frame())
    hands = {"door_opened": em.open_door, "lid_removed": em.remove_lid, "box_removed": em.remove_box}
    return em, world, hands


def test_closed_loop_through_the_emulator(cfg, tmp_path):
    em, world, hands = emulated(cfg)
    out = tmp_path / "emulated.hdf5"
    run = trial_on_world(cfg, "competent", 1, out, world)
    err = []

    def check(rec):
        r = em.robot  # the emulated robot's true pose (the frame of this step shows it)
        if rec.robot is not None:
            err.append(math.hypot(rec.robot.x_cm - r.x_cm, rec.robot.y_cm - r.y_cm))

    try:
        recs, summary = run_manually(run, hands, check)
    finally:
        em.close()
    assert run.status == "completed"
    assert summary["left_start_box_s"] is not None and summary["duration_s"] == pytest.approx(12.0, abs=0.05)
    assert summary["approach_count"] >= 1
    assert len(err) > 0.97 * len(recs) and np.median(err) < 0.2, np.median(err)
    # the robot went where the behaviour sent it: every command arrived, and it moved
    # one per step; the emulator read each at its next frame, so the last step's (and the closing stop)
    # are still in its socket
    assert [c[1] for c in em.commands] == list(range(1, len(recs)))
    path_cm = sum(math.hypot(b.robot.x_cm - a.robot.x_cm, b.robot.y_cm - a.robot.y_cm)
                  for a, b in zip(recs, recs[1:]) if a.robot is not None and b.robot is not None)
    assert path_cm > 50.0
    assert world.link.reports > 0.9 * len(recs)  # odometry came back
    tr = read_track(out)
    assert summarise(tr, cfg)["follow_total_s"] == summary["follow_total_s"]


def test_camera_failing_mid_trial(cfg, tmp_path):
    em, world, hands = emulated(cfg, seed=4)
    out = tmp_path / "failed.hdf5"
    run = trial_on_world(cfg, "competent", 2, out, world)
    fail_at = None

    def maybe_fail(rec):
        nonlocal fail_at
        if fail_at is not None:
            em.step()  # the tank goes on without the camera (lockstep: nobody reads frames to drive it)
        elif rec.stage == Stage.TRIAL and rec.trial_time_s >= 3.0:
            em.fail_camera()
            fail_at = rec.step + 1

    try:
        recs, summary = run_manually(run, hands, maybe_fail)
        assert fail_at is not None and run.status == "completed"
        lost = recs[fail_at:]
        assert len(lost) > 150
        assert all(r.quality == 0.0 and r.fish == [None] and r.robot is None and r.target_cm is None for r in lost)
        # what reached the robot after the failure: hold still, every step
        sent_after = [c for c in em.commands if c[1] > fail_at]
        assert sent_after and all(c[2] is None for c in sent_after)
        assert any(c[2] is not None for c in em.commands if c[1] <= fail_at)
        # and the robot does hold still (the emulated tank goes on without the camera)
        for _ in range(25):
            em.step()
        x0, y0 = em.robot.x_cm, em.robot.y_cm
        for _ in range(25):
            em.step()
        assert abs(em.robot.speed_cm_s) < 0.05 and math.hypot(em.robot.x_cm - x0, em.robot.y_cm - y0) < 0.05
    finally:
        em.close()
    tr = read_track(out)
    assert int(np.sum(tr.tankside["quality"] == 0.0)) == len(lost)
    assert tr.params["hardware"]["frames_lost"] == len(lost)
    assert "emulated failure" in tr.params["hardware"]["camera_status"]
    ev = [e for e in tr.events if e.type == "camera"]
    assert len(ev) == 1 and ev[0].t_s == pytest.approx(fail_at * cfg.dt_s) and "holds still" in ev[0].text
    assert summarise(tr, cfg)["duration_s"] == pytest.approx(12.0, abs=0.05)


@pytest.mark.timeout(120)
def test_real_time_through_the_mjpeg_camera(tmp_path):
    """The rehearsal path: the emulator in real time, its camera opened by URL like an IP camera
    (LiveCameraSource), the trial paced by PacedRunner, prompts acknowledged from another thread; the
    camera is unplugged mid-trial and plugged back: the robot holds still, then the trial goes on."""
    from controller.pacing import PacedRunner

    cfg = load_config(None, {"protocol": {"acclimatisation_s": 1.0, "trial_duration_s": 6.0,
                                          "lid_prompt_after_s": 0.5, "box_prompt_after_s": 0.5,
                                          "max_emergence_s": 30.0}})
    speed = 2.0
    em = RobotEmulator(cfg, resolution_px=RES, seed=3)
    bg = tmp_path / "empty.png"
    cv2.imwrite(str(bg), em.empty_frame())
    em.start(speed)
    url = em.serve_mjpeg("127.0.0.1:0")
    hands = {"door_opened": em.open_door, "lid_removed": em.remove_lid, "box_removed": em.remove_box}
    finished = threading.Event()
    result = {}
    recs = []
    try:
        run = real_trial(cfg, "competent", 5, tmp_path / "rt.hdf5", camera=url, tank_corners=em.tank_corners_text(),
                         robot_udp=em.address_text, background=str(bg))
        runner = PacedRunner(run, speed=speed, on_record=recs.append,
                             on_finish=lambda s, status: (result.update(summary=s, status=status), finished.set()))
        runner.start()
        done = set()
        unplugged = None
        deadline = time.monotonic() + 90
        while not finished.is_set() and time.monotonic() < deadline:
            for kind in list(run.pending_prompts):
                if kind not in done:
                    hands[kind]()
                    runner.acknowledge(kind)
                    done.add(kind)
            tt = run.trial_time_s
            if unplugged is None and tt is not None and tt >= 1.0:
                em.fail_camera()
                unplugged = time.monotonic()
            elif unplugged is not None and em.camera_failed and time.monotonic() - unplugged > 1.0:
                em.restore_camera()
            time.sleep(0.02)
        assert finished.wait(5), "the trial did not finish"
        runner.join(5)
    finally:
        em.close()
    assert runner.error is None, runner.error
    assert result["status"] == "completed"
    s = result["summary"]
    assert s["left_start_box_s"] is not None and s["duration_s"] == pytest.approx(6.0, abs=0.05)
    hw = read_track(tmp_path / "rt.hdf5").params["hardware"]
    assert hw["camera_reconnects"] >= 1 and hw["frames_lost"] > 10
    assert hw["frames"] + hw["frames_lost"] == run.step_index and hw["odometry_reports"] > 0
    cam = [e for e in run.events if e.type == "camera"]
    assert len(cam) == 2 and "holds still" in cam[0].text and "back" in cam[1].text
    t_lost, t_back = cam[0].t_s, cam[1].t_s
    lost = [r for r in recs if t_lost - 1e-9 <= r.t_s < t_back - 1e-9]
    assert len(lost) > 10 and lost[0].stage == Stage.TRIAL
    assert all(r.quality == 0.0 and r.fish == [None] and r.robot is None and r.target_cm is None for r in lost)
    back = [r for r in recs if r.t_s >= t_back - 1e-9]
    assert any(r.target_cm is not None for r in back)  # the robot moves on once frames are back
    assert len(em.commands) >= 0.95 * run.step_index


# -- bad set-ups --------------------------------------------------------------------------------------------
def test_bad_setups_are_one_line_errors(cfg, video, tmp_path):
    path, corners = video
    ok = dict(camera=str(path), tank_corners=corners, robot_udp="127.0.0.1:9")
    cases = [
        (dict(ok, tank_corners="1,2;3,4"), "exactly four points"),
        (dict(ok, camera=str(tmp_path / "none.avi")), "not a device index"),
        (dict(ok, camera=str(tmp_path)), "not a device index"),
        (dict(ok, robot_udp="robot"), "host:port"),
        (dict(ok, robot_udp="no-such-robot.invalid:9000"), "cannot resolve"),
        (dict(ok, robot_udp=None), "needs the robot"),
        (dict(ok, tank_corners="0,0;2000,0;2000,2000;0,2000"), "outside the 512x512 px camera frame"),
        (dict(ok, background=str(tmp_path / "none.png")), "background image not found"),
    ]
    (tmp_path / "junk.avi").write_bytes(b"not a video")
    cases.append((dict(ok, camera=str(tmp_path / "junk.avi")), "cannot open video"))
    for kw, words in cases:
        with pytest.raises(HardwareError, match=words) as info:
            real_trial(cfg, "competent", 1, tmp_path / "x.hdf5", **kw)
        assert "\n" not in str(info.value)


def test_frames_of_the_wrong_size_are_lost_not_a_crash(cfg, video, tmp_path, robot_socket):
    path, corners = video
    bg = tmp_path / "bg.png"
    cv2.imwrite(str(bg), np.full((RES + 8, RES + 8), 190, np.uint8))  # a background of another camera
    host, port = robot_socket.getsockname()
    run = real_trial(cfg, "competent", 1, tmp_path / "x.hdf5", camera=str(path), tank_corners=corners,
                     robot_udp=f"{host}:{port}", background=str(bg))
    for _ in range(10):
        rec = run.step()
        assert rec.quality == 0.0 and rec.target_cm is None
    assert run.world.bad_frames == 10
    ev = [e for e in run.events if e.type == "camera"]
    assert len(ev) == 1 and "520x520 px" in ev[0].text
    run.abort("test")
    run.finish()
    assert all(g["target_cm"] is None for g in drain(robot_socket))


# -- the command-line tools ------------------------------------------------------------------------------------
def _python(*args, stdin=None, timeout=60):
    import subprocess
    import sys

    return subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=timeout, input=stdin)


def test_background_tool_photographs_the_tank(video, tmp_path, capsys):
    path, _ = video
    out = tmp_path / "empty.png"
    p = _python("-m", "controller.hardware.background", "--camera", str(path), "--out", str(out), "--frames", "9")
    assert p.returncode == 0, p.stderr
    img = cv2.imread(str(out), cv2.IMREAD_GRAYSCALE)
    assert img.shape == (RES, RES)
    # the median over the whole video holds neither the fish nor the replica: at the robot's circle the
    # floor is as light as elsewhere (the replica is drawn at grey level 40, the floor ~190 minus lighting)
    ren = CameraRenderer(load_config(None).camera, load_config(None).tank, resolution_px=RES, seed=5)
    u, v = ren.world_to_px(*robot_pose(0.0)[:2])
    assert img[int(round(v)), int(round(u))] > 120
    from controller.hardware.background import main as background_main

    assert background_main(["--camera", str(tmp_path / "no.avi"), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a device index" in err


def test_trial_tool_refuses_bad_setups_in_one_line(video, tmp_path, capsys):
    from controller.hardware.__main__ import main

    path, corners = video
    base = ["--camera", str(path), "--out", str(tmp_path / "t.hdf5")]
    for extra, words in [
        (["--tank-corners", "1,2;3,4", "--robot-udp", "127.0.0.1:9"], "exactly four points"),
        (["--tank-corners", corners, "--robot-udp", "127.0.0.1"], "host:port"),
        (["--tank-corners", corners], "needs the robot"),
        (["--tank-corners", corners, "--robot-udp", "127.0.0.1:9", "--config", str(tmp_path / "no.toml")],
         "configuration file not found"),
        (["--tank-corners", corners, "--mode", "bogus"], "--mode must name a leader (competent, fixed"),
        (["--tank-corners", corners, "--leader", "no_such_module:Leader"], "no_such_module"),
        # a plug-in leader is a mode of the real tank too (installed here: examples/wall_leader)
        (["--tank-corners", corners, "--mode", "wall"], "mode 'wall' needs the robot"),
    ]:
        assert main(base + extra) == 2
        err = capsys.readouterr().err
        assert words in err and err.count("\n") == 1, err


@pytest.mark.timeout(30)
def test_reconnecting_camera_comes_back_with_a_continuous_clock(cfg):
    from controller.hardware.camera import ReconnectingCamera
    from controller.tracking.sources import SourceError

    em = RobotEmulator(cfg, resolution_px=128, seed=1)
    opened = []

    def opener():
        if em.camera_failed:
            raise SourceError("cannot open camera 0")  # still unplugged
        cam = em.camera()
        opened.append(cam)
        return cam

    rc = ReconnectingCamera(opener, retry_s=0.05)
    try:
        first = [rc.read() for _ in range(3)]
        assert [f.index for f in first] == [0, 1, 2] and rc.status == "ok"
        em.fail_camera()
        assert rc.read() is None and rc.status.startswith("reconnecting: camera failed")
        assert rc.read() is None  # returns at once while it is down
        time.sleep(0.2)
        assert rc.status.startswith("reconnecting") and "retry: cannot open camera 0" in rc.status
        em.restore_camera()
        deadline = time.monotonic() + 5
        while rc.status != "ok" and time.monotonic() < deadline:
            time.sleep(0.02)
        assert rc.status == "ok" and rc.reconnects == 1 and len(opened) == 2
        f = rc.read()
        assert f is not None and f.index == 3 and f.t_s > first[-1].t_s  # the clock went on
        assert opened[0].status.startswith("failed")  # the old one was closed / left behind
    finally:
        rc.close()
        em.close()
    assert rc.status == "ended" and rc.read() is None



def test_a_recorded_trial_from_a_video_file_decodes_its_frames_into_the_recorders_ring(cfg, video, robot_socket, tmp_path):
    """The real-camera path through the same interface as the simulated camera: the world hands the
    recorder (``frame_buffers``) on to its source, the file's frames are converted into the ring's slots
    (no copy in the step), and the track is the one of the same trial without recording."""
    from controller.video import VideoSettings, read_index
    from controller.video.attach import record_video

    path, corners = video
    host, port = robot_socket.getsockname()
    plain, recorded = (real_trial(cfg, "competent", 3, tmp_path / name, camera=str(path), tank_corners=corners,
                                  robot_udp=f"{host}:{port}", experimenter=ManualExperimenter())
                       for name in ("plain.hdf5", "rec.hdf5"))
    rec = record_video(recorded, VideoSettings(queue_frames=250))  # room for every frame: none dropped
    assert recorded.world.frame_buffers is rec and recorded.world.source.frame_buffers is rec
    steps = in_ring = 0
    for _ in range(60):
        a, b = plain.step(), recorded.step()
        frame = recorded.world.last_frame
        in_ring += any(np.shares_memory(frame, rec._slots[s]) for s in range(250))  # noqa: SLF001
        assert np.array_equal(plain.world.last_frame, frame)
        assert (a.fish, a.robot) == (b.fish, b.robot)
        steps += 1
    rec.close()
    assert in_ring == steps
    index = read_index(tmp_path / "rec.hdf5")
    assert (index.frames, index.dropped) == (steps, 0)
    plain.world.close()
    recorded.world.close()
