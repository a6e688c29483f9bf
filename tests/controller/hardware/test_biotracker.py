"""BioTracker as the pose source: its position format (parse, write, the arena-to-world frame), and a fake
BioTracker process (tests/support/fake_biotracker.py: a real subprocess replaying a track file over a real TCP
socket) feeding BioTrackerSource, a RealTankWorld and a whole trial in place of the camera and tracker."""

from __future__ import annotations

import json
import math
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from controller.config import load_config
from controller.hardware import HardwareError, RealTankWorld, UdpRobotLink, real_trial, trial_on_world
from controller.hardware.biotracker import (BioTrackerEntity, BioTrackerFormatError, BioTrackerSource,
                                            format_positions, parse_biotracker_address, parse_positions,
                                            to_world)
from controller.hardware.settings import HardwareSettings
from controller.hardware.trial import camera_kind
from controller.loop import run_unpaced, simulated_trial
from controller.tracking.sources import SourceError
from controller.tracks import read_track

ROOT = Path(__file__).resolve().parents[3]
SHORT = {"protocol": {"acclimatisation_s": 1.0, "trial_duration_s": 4.0, "lid_prompt_after_s": 0.5,
                      "box_prompt_after_s": 0.5, "max_emergence_s": 60.0}}
RATE_HZ = 100.0  # the fake replays four times faster than 25 Hz: the tests stay short


@pytest.fixture(scope="module")
def cfg():
    return load_config(None, SHORT)


@pytest.fixture(scope="module")
def track(cfg, tmp_path_factory):
    """A simulated trial with two fish and the replica: what BioTracker would have tracked."""
    path = tmp_path_factory.mktemp("bt") / "replayed.hdf5"
    run_unpaced(simulated_trial(cfg, "competent", 3, path, n_fish=2))
    return path, read_track(path)


class FakeBioTracker:
    def __init__(self, track_path, *extra: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "tests.support.fake_biotracker", str(track_path), "--listen", "127.0.0.1:0",
             "--rate", str(RATE_HZ), *extra], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if not line.startswith("listening "):
            self.proc.kill()
            raise RuntimeError(f"fake BioTracker did not start: {line!r} {self.proc.stderr.read()}")
        self.address = line.split()[1]

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.proc.terminate()
        self.proc.wait(timeout=5)


def free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


# -- the format (pure) -------------------------------------------------------------------------------------
def test_parses_a_message_as_biotracker_writes_it():
    line = ("frame:1234;polygon:4;0x0;100x0;100x100;0x100;fishcount:2;"
            "1,12.5,80.25,1.5708,90,3.5,1.25,1700000000123,F&2,50,50,-0.5,-28.6479,12,4,1700000000123,T;end\n")
    m = parse_positions(line)
    assert m.frame == 1234 and m.polygon == [(0, 0), (100, 0), (100, 100), (0, 100)]
    a, b = m.entities
    assert (a.id, a.x_cm, a.y_cm, a.orientation_rad, a.width, a.timestamp_ms, a.is_robot) == \
        (1, 12.5, 80.25, 1.5708, 3.5, 1700000000123, False)
    assert b.id == 2 and b.is_robot and b.orientation_rad == -0.5
    assert parse_positions("frame:7;polygon:0;fishcount:0;end").entities == []


@pytest.mark.parametrize("bad, why", [
    ("frame:1;polygon:0;fishcount:1;end", "fishcount 1 but 0"),
    ("frame:1;polygon:0;fishcount:1;1,2,3,0.1,5.7,1,1,0,F", "ends with"),
    ("frame:x;polygon:0;fishcount:0;end", "frame 'x'"),
    ("frame:1;polygon:2;1x2;fishcount:0;end", "announces 2 vertices"),
    ("frame:1;polygon:1;1-2;fishcount:0;end", "polygon vertex '1-2'"),
    ("frame:1;polygon:0;fishcount:1;1,2,oops,0.1;end", "y_cm 'oops'"),
])
def test_malformed_messages_say_what_is_wrong(bad, why):
    with pytest.raises(BioTrackerFormatError, match=why):
        parse_positions(bad)


def test_format_round_trips():
    ents = [BioTrackerEntity(1, 10.25, 20.5, 0.75, 3.0, 1.0, 99, False),
            BioTrackerEntity(2, 60.0, 40.0, -2.0, 12.0, 4.0, 99, True)]
    m = parse_positions(format_positions(42, ents, [(0.0, 0.0), (100.0, 0.0)]))
    assert m.frame == 42 and m.polygon == [(0.0, 0.0), (100.0, 0.0)]
    assert [(e.id, e.x_cm, e.y_cm, e.orientation_rad, e.is_robot) for e in m.entities] == \
        [(1, 10.25, 20.5, 0.75, False), (2, 60.0, 40.0, -2.0, True)]


def test_arena_to_world_frame_by_hand():
    # a 100 x 80 cm arena: BioTracker's (60, 30) from the top-left, y down -> (10, 10) from the centre, y up;
    # heading 0.5 rad turning clockwise on screen is -0.5 rad counter-clockwise in the world
    p = to_world(60.0, 30.0, 0.5, "top_left", 100.0, 80.0)
    assert (p.x_cm, p.y_cm, p.heading_rad) == pytest.approx((10.0, 10.0, -0.5))
    assert to_world(0.0, 0.0, 0.0, "top_left", 100.0, 80.0).y_cm == pytest.approx(40.0)
    assert to_world(3.0, -4.0, 1.0, "centre", 100.0, 80.0) == to_world(3.0, -4.0, 1.0, "centre", 1.0, 1.0)
    assert parse_biotracker_address("biotracker:tracker.lab") == ("tracker.lab", 54444)
    assert parse_biotracker_address("biotracker:127.0.0.1:6000") == ("127.0.0.1", 6000)
    assert camera_kind("biotracker:127.0.0.1:6000") == "biotracker"
    with pytest.raises(HardwareError, match="port"):
        camera_kind("biotracker:host:99999")


# -- a fake BioTracker process over TCP -----------------------------------------------------------------
def close_to(pose, xy, cs, tol_cm=2e-3):
    return (math.hypot(pose.x_cm - xy[0], pose.y_cm - xy[1]) < tol_cm
            and abs(math.remainder(pose.heading_rad - math.atan2(cs[1], cs[0]), 2 * math.pi)) < 1e-3)


def test_replayed_stream_gives_the_tracks_poses(cfg, track):
    path, tr = track
    with FakeBioTracker(path, "--robot-flag", "--garbage") as fake:
        src = BioTrackerSource(f"biotracker:{fake.address}", n_fish=2, width_cm=100.0, height_cm=100.0)
        frames = []
        while True:
            pf = src.read(2.0)
            if pf is None:
                break
            frames.append(pf)
        src.close()
    assert src.status.startswith("failed: BioTracker closed the connection")
    assert src.bad_messages == 1  # the garbage line, skipped
    assert len(frames) > 0.5 * tr.n_steps
    assert [f.frame for f in frames] == sorted({f.frame for f in frames})  # in order, none twice
    fish, robot = tr.fish, tr.robot
    for f in frames:
        k = f.frame
        for slot in range(2):
            assert close_to(f.fish[slot], fish[slot].positions[k], fish[slot].orientations[k]), (k, slot)
        assert close_to(f.robot, robot.positions[k], robot.orientations[k]), k
        assert f.quality == 1.0 and f.fish_quality == [1.0, 1.0]
    assert frames[-1].frame == tr.n_steps - 1


def test_a_trial_runs_on_biotrackers_poses(cfg, track, tmp_path):
    """The same TrialRun over a RealTankWorld whose poses come from BioTracker; commands go out over UDP."""
    path, tr = track
    robot = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    robot.bind(("127.0.0.1", 0))
    robot.setblocking(False)
    out = tmp_path / "on-biotracker.hdf5"
    with FakeBioTracker(path, "--robot-flag") as fake:
        src = BioTrackerSource(f"biotracker:{fake.address}", n_fish=2, width_cm=100.0, height_cm=100.0)
        link = UdpRobotLink("127.0.0.1:%d" % robot.getsockname()[1], cfg)
        world = RealTankWorld(cfg, src, None, link, n_fish=2)
        assert world.tracker is None and world.gives_poses
        run = trial_on_world(cfg, "competent", 1, out, world)
        seen = []
        for _ in range(80):
            for kind in list(run.pending_prompts):
                run.acknowledge(kind)
            rec = run.step()
            seen.append((rec, src.last.frame if src.last is not None else None))
        run.request_stop("enough")
        while not run.done:
            run.step()
        run.finish()
    datagrams = []
    while True:
        try:
            datagrams.append(json.loads(robot.recvfrom(4096)[0]))
        except BlockingIOError:
            break
    robot.close()
    matched = 0
    for rec, k in seen:
        if rec.fish[0] is not None and k is not None:
            f0 = tr.fish[0]
            matched += close_to(rec.fish[0], f0.positions[k], f0.orientations[k])
    assert matched > 0.9 * len(seen)
    assert len(datagrams) >= 80  # one command per step, and the closing "hold still"
    written = read_track(out)
    assert written.n_steps >= 80 and written.params["hardware"]["biotracker_messages"] > 40
    assert written.params["hardware"]["latency_n"] >= 70


def test_real_trial_takes_a_biotracker_camera_without_corners(cfg, track, tmp_path):
    path, _ = track
    with FakeBioTracker(path) as fake:
        run = real_trial(cfg, None, 0, tmp_path / "fish-only.hdf5", camera=f"biotracker:{fake.address}",
                         tank_corners=None, robot_udp=None, n_fish=2)
        recs = [run.step() for _ in range(10)]
        run.request_stop("enough")
        while not run.done:
            run.step()
        run.finish()
    assert sum(r.fish[0] is not None for r in recs) >= 8


def test_a_biotracker_that_is_not_listening_is_refused_in_one_line(cfg, tmp_path):
    port = free_port()
    with pytest.raises(SourceError, match=f"BioTracker is not listening on 127.0.0.1:{port}"):
        BioTrackerSource(f"biotracker:127.0.0.1:{port}", n_fish=1, width_cm=100, height_cm=100,
                         settings=HardwareSettings(biotracker_connect_timeout_s=1.0))
    with pytest.raises(HardwareError, match=f"BioTracker is not listening on 127.0.0.1:{port}") as e:
        real_trial(cfg, None, 0, tmp_path / "x.hdf5", camera=f"biotracker:127.0.0.1:{port}", tank_corners=None,
                   robot_udp=None)
    assert "\n" not in str(e.value)
    assert not (tmp_path / "x.hdf5").exists()


def test_the_last_pose_before_the_stream_ends_is_read_before_the_end():
    """The reader keeps only the newest pose; the end of the stream must not replace it (a reader that
    comes late still gets the stream's last frame, then the end)."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    src = BioTrackerSource(f"biotracker:127.0.0.1:{port}", n_fish=1, width_cm=100.0, height_cm=100.0)
    conn, _ = server.accept()
    conn.sendall(b"".join(f"frame:{k};polygon:0;fishcount:1;1,{10 + k},20,0.5,3,1,1,0,F;end\n".encode()
                          for k in range(5)))
    conn.close()
    server.close()
    src._thread.join(5)  # the reader has read everything and seen the end before anyone reads
    last = src.read(2.0)
    assert last is not None and last.frame == 4, last
    assert src.read(2.0) is None and src.status == "failed: BioTracker closed the connection"
    src.close()
