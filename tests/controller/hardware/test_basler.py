"""Basler cameras through pypylon, on pylon's emulated camera (PYLON_CAMEMU, shipped in the pypylon wheel):
selection by serial number or ``basler:``, exposure, gain and frame rate applied, frames into a
RealTankWorld, and a serial that is not attached refused in one line. Skipped (with the reason) where
pypylon is not installed or does not load."""

from __future__ import annotations

import os

os.environ.setdefault("PYLON_CAMEMU", "2")  # before pylon's first use: two emulated cameras

import numpy as np
import pytest

from controller.config import load_config
from controller.hardware import HardwareError, RealTankWorld
from controller.hardware.basler import BaslerCamera, attached_serials, is_basler, parse_basler
from controller.hardware.settings import HardwareSettings
from controller.hardware.trial import camera_kind, open_camera
from controller.tracking.calibration import Calibration
from controller.tracking.sources import SourceError

try:
    SERIALS = attached_serials()
    WHY = "" if SERIALS else "pylon sees no emulated camera (PYLON_CAMEMU was set too late?)"
except SourceError as err:
    SERIALS, WHY = [], str(err)

needs_pylon = pytest.mark.skipif(not SERIALS, reason=f"Basler tests need pypylon: {WHY}")


def test_camera_texts_that_name_a_basler():
    assert is_basler("basler:") and is_basler("basler:40012345") and is_basler("40012345")
    assert is_basler("0815-0001") and not is_basler("0") and not is_basler("12") and not is_basler("video.avi")
    s = parse_basler("basler:40012345?exposure_us=8000&gain_db=1.5&frame_rate_hz=30")
    assert (s.serial, s.exposure_us, s.gain_db, s.frame_rate_hz) == ("40012345", 8000.0, 1.5, 30.0)
    d = parse_basler("basler:", HardwareSettings(basler_exposure_us=500.0, basler_frame_rate_hz=20.0))
    assert (d.serial, d.exposure_us, d.gain_db, d.frame_rate_hz) == (None, 500.0, None, 20.0)
    with pytest.raises(SourceError, match="unknown Basler setting 'shutter'"):
        parse_basler("basler:1?shutter=3")
    with pytest.raises(HardwareError, match="exposure_us must be > 0"):
        camera_kind("basler:1?exposure_us=-3")
    assert camera_kind("basler:0815-0000") == "basler"


@needs_pylon
def test_emulated_camera_by_serial_with_exposure_gain_and_rate():
    serial = SERIALS[-1]
    cam = BaslerCamera(f"basler:{serial}?exposure_us=5000&gain_db=3&frame_rate_hz=40", timeout_s=2.0)
    try:
        assert cam.serial == serial
        assert cam.applied["exposure_us"] == pytest.approx(5000.0, rel=0.01)
        assert cam.applied["gain_db"] == pytest.approx(3.0, abs=0.1)
        assert cam.applied["frame_rate_hz"] == pytest.approx(40.0, rel=0.01)
        frames = [cam.read() for _ in range(5)]
    finally:
        cam.close()
    assert all(f is not None for f in frames), cam.status
    assert frames[0].image.shape == (cam.height, cam.width) and frames[0].image.dtype == np.uint8
    assert [f.index for f in frames] == [0, 1, 2, 3, 4]
    ts = [f.t_s for f in frames]
    assert ts[0] == 0.0 and all(b > a for a, b in zip(ts, ts[1:]))
    assert all(f.captured_s is not None for f in frames)
    assert cam.status == "ended"


@needs_pylon
def test_bare_serial_and_first_camera_through_open_camera():
    src = open_camera(SERIALS[0], HardwareSettings(camera_retry_s=0, basler_exposure_us=2000.0))
    try:
        assert isinstance(src, BaslerCamera) and src.serial == SERIALS[0]
        assert src.applied == {"exposure_us": pytest.approx(2000.0, rel=0.01)}
        assert src.read(2.0) is not None
    finally:
        src.close()
    first = open_camera("basler:")  # reopened in the background if it fails: wrapped
    try:
        f = first.read(2.0)
        assert f is not None and first.inner.serial == SERIALS[0]
    finally:
        first.close()


@needs_pylon
def test_a_real_tank_world_reads_the_basler_frames():
    cfg = load_config(None)
    cam = BaslerCamera(f"basler:{SERIALS[0]}", timeout_s=2.0)
    w, h = cam.width, cam.height
    cal = Calibration([(10, 10), (w - 10, 10), (w - 10, h - 10), (10, h - 10)], 100.0, 100.0)
    world = RealTankWorld(cfg, cam, cal, None, n_fish=1, background=np.full((h, w), 128, np.uint8))
    try:
        for _ in range(3):
            world.observe()
            world.advance()
        assert world.frames == 3 and world.frames_lost == 0
    finally:
        world.close()


@needs_pylon
def test_a_serial_that_is_not_attached_is_refused_in_one_line():
    with pytest.raises(HardwareError) as e:
        open_camera("basler:99999999")
    msg = str(e.value)
    assert "Basler camera 99999999 is not attached" in msg and SERIALS[0] in msg and "\n" not in msg
