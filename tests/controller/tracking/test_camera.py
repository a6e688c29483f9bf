"""The simulated top camera and the frame sources."""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np
import pytest

from controller.config import TanksideConfig
from controller.sim.camera import DrawnBox, CameraRenderer, DrawnBody, body_outline
from controller.tracking.sources import LiveCameraSource, SimulatedCamera, SourceError, VideoFileSource

CFG = TanksideConfig()


def cam(res=512, seed=0):
    return CameraRenderer(CFG.camera, CFG.tank, resolution_px=res, seed=seed)


def test_body_outline_is_centred_and_of_real_size():
    o = body_outline(3.0, 0.22)
    assert o[:, 0].max() - o[:, 0].min() == pytest.approx(3.0)
    assert o[:, 1].max() - o[:, 1].min() == pytest.approx(0.66, abs=0.02)
    # area centroid at the origin (shoelace): the drawn body is centred on the pose
    x, y = o[:, 0], o[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    assert ((x + xn) * c).sum() == pytest.approx(0, abs=1e-9)


def test_frames_are_deterministic_given_the_seed_and_vary_per_frame():
    e = [DrawnBody(3.0, -4.0, 1.0, 3.0, "fish"), DrawnBody(-10, 10, 0.0, 3.5, "robot")]
    a, b = cam(seed=5), cam(seed=5)
    fa = [a.render(e) for _ in range(3)]
    fb = [b.render(e) for _ in range(3)]
    assert all(np.array_equal(x, y) for x, y in zip(fa, fb))
    assert not np.array_equal(cam(seed=6).render(e), fa[0])
    assert any(not np.array_equal(fa[0], f) for f in fa[1:])  # the noise changes from frame to frame


def test_scene_contents_box_lighting_and_bodies():
    c = cam(res=1024)
    box_in = c.render([], DrawnBox(True, True, False), noise_index=0).astype(int)
    box_out = c.render([], DrawnBox(False, False, False), noise_index=0).astype(int)
    u, v = c.world_to_px(*c.tank.door)
    assert box_in[int(v), int(u)] < box_out[int(v), int(u)] - 30  # the closed door's wall
    open_door = c.render([], DrawnBox(True, True, True), noise_index=0).astype(int)
    assert abs(open_door[int(v), int(u)] - box_out[int(v), int(u)]) < 30  # an open door is a gap
    # uneven lighting: the centre is lighter than near a corner of the floor
    uc, vc = c.world_to_px(0, 0)
    uk, vk = c.world_to_px(45, 45)
    assert box_out[int(vc), int(uc)] > box_out[int(vk), int(uk)] + 10
    # the walls outside the area are darker than the floor
    assert box_out[5, 5] < box_out[int(vc), int(uc)] - 50
    # a fish: dark, and its dark pixels are centred on its pose and as long as the fish
    img = c.render([DrawnBody(10.0, -5.0, 0.0, 3.0, "fish")], DrawnBox(False, False, False), noise_index=0)
    d = np.clip(box_out - img.astype(int), 0, None)
    d[d < 30] = 0
    ys, xs = np.nonzero(d)
    w = d[ys, xs]
    x_cm, y_cm = c.px_to_world((xs * w).sum() / w.sum(), (ys * w).sum() / w.sum())
    assert (x_cm, y_cm) == pytest.approx((10.0, -5.0), abs=0.05)
    assert (xs.max() - xs.min() + 1) / c.px_per_cm == pytest.approx(3.0, abs=0.25)


def test_resolution_up_to_2040():
    assert cam(res=2040).render([DrawnBody(0, 0, 0, 3, "fish")]).shape == (2040, 2040)
    with pytest.raises(ValueError, match="2040"):
        cam(res=4096)


def _video(path, frames, fps=25.0):
    h, w = frames[0].shape
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h), False)
    for f in frames:
        vw.write(f)
    vw.release()


def test_video_file_source_reads_frames_with_timestamps_then_ends(tmp_path):
    c = cam(res=256)
    _video(tmp_path / "v.avi", [c.render([DrawnBody(0, 0, 0, 3, "fish")]) for _ in range(12)], fps=20.0)
    src = VideoFileSource(tmp_path / "v.avi")
    assert src.fps == pytest.approx(20.0) and src.frame_count == 12
    assert len(src.sample(5)) == 5  # the background sample rewinds the file
    got = list(src)
    assert len(got) == 12 and src.status == "ended"
    assert got[3][0] == pytest.approx(3 / 20.0)
    assert got[0][1].shape == (256, 256) and got[0][1].dtype == np.uint8
    assert src.read() is None
    src.close()


def test_video_file_source_bad_files(tmp_path):
    with pytest.raises(SourceError, match="not found"):
        VideoFileSource(tmp_path / "missing.avi")
    (tmp_path / "junk.avi").write_bytes(b"this is not a video" * 100)
    with pytest.raises(SourceError, match="cannot open"):
        VideoFileSource(tmp_path / "junk.avi")


class _StuckCapture:
    """A camera whose driver hangs after two frames (read blocks until released)."""

    def __init__(self):
        self.n = 0
        self.release_event = threading.Event()

    def isOpened(self):
        return True

    def read(self):
        self.n += 1
        if self.n <= 2:
            return True, np.full((8, 8, 3), 100, np.uint8)
        self.release_event.wait(5.0)
        return False, None

    def release(self):
        self.release_event.set()


def test_live_camera_source_never_waits_forever():
    cap = _StuckCapture()
    src = LiveCameraSource(capture=cap, timeout_s=0.3)
    got = 0
    t0 = time.monotonic()
    while src.read() is not None:
        got += 1
    assert time.monotonic() - t0 < 2.0
    assert 1 <= got <= 2 and src.status.startswith("failed")
    src.close()


def test_live_camera_source_missing_device():
    with pytest.raises(SourceError):
        LiveCameraSource(device="/nonexistent/video-device")


def test_simulated_camera_renders_the_world_truth():
    from controller.sim.world import SimulatedWorld

    w = SimulatedWorld(CFG, np.random.default_rng(1), n_fish=2, with_robot=True, fish_in_box=False)
    src = SimulatedCamera(cam(res=400), w, max_frames=3)
    frames = list(src)
    assert len(frames) == 3 and src.status == "ended"
    assert frames[0][1].shape == (400, 400)
    # three dark bodies in the frame
    bg = src.renderer.render([], DrawnBox(False, False, False), noise_index=0).astype(int)
    dark = (bg - frames[0][1].astype(int)) > 40
    n, _ = cv2.connectedComponents(dark.astype(np.uint8))
    assert n - 1 >= 2  # two or three (bodies may touch)
