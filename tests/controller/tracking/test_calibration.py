"""Calibration: pixel <-> world (cm, y up) through the homography of the four tank corners."""

from __future__ import annotations

import math

import pytest

from controller.config import TanksideConfig
from controller.sim.camera import CameraRenderer
from controller.tracking.calibration import Calibration, CalibrationError, parse_corners


def test_parse_four_points():
    assert parse_corners("10,20; 110,20;110,120;10,120") == [(10, 20), (110, 20), (110, 120), (10, 120)]


@pytest.mark.parametrize(
    "text, words",
    [
        ("10,20;110,20;110,120", "exactly four"),
        ("10,20;110,20;110,120;10,120;5,5", "exactly four"),
        ("10,20;110,20;110,120;10", "not 'x,y'"),
        ("10,20;110,x;110,120;10,120", "not two numbers"),
        ("10,20;110,20;10,120;110,120", "no area"),  # bow-tie: the last two swapped, the halves cancel
        ("10,20;110,20;60,50;10,120", "convex"),  # a dart: the third corner pushed inwards
        ("10,20;10,120;110,120;110,20", "counter-clockwise"),
        ("110,20;110,120;10,120;10,20", "top-left"),  # clockwise, but starting top-right
        ("10,20;10,20;10,20;10,20", "no area"),
    ],
)
def test_bad_corners_are_rejected_with_a_reason(text, words):
    with pytest.raises(CalibrationError, match=words):
        Calibration.from_text(text)


def test_square_corners_map_to_world_corners_y_up():
    # corners 0..1000 px: the pixel (0, 0) is the world's top-left (-50, +50); 10 px per cm
    cal = Calibration([(0, 0), (1000, 0), (1000, 1000), (0, 1000)])
    x, y = cal.px_to_cm(0, 0)
    assert (x, y) == pytest.approx((-50, 50))
    x, y = cal.px_to_cm(500, 500)
    assert (x, y) == pytest.approx((0, 0), abs=1e-9)
    # 100 px right and 100 px down = +10 cm in x and -10 cm in y (image is y-down)
    assert cal.px_to_cm(600, 600) == pytest.approx((10, -10))
    assert cal.px_per_cm == pytest.approx(10.0)
    # an image direction pointing up (dv < 0) is the world's +y: 90 degrees
    assert cal.direction_to_world(500, 500, 0.0, -1.0) == pytest.approx(math.pi / 2)


def test_round_trip_pixel_cm_pixel_under_perspective():
    cal = Calibration([(103.5, 88.0), (905.0, 120.0), (870.0, 930.0), (80.0, 880.0)])  # a tilted camera
    for u, v in [(103.5, 88.0), (500.0, 500.0), (850.3, 200.7), (120.0, 860.0), (640.25, 333.75)]:
        x, y = cal.px_to_cm(u, v)
        assert cal.cm_to_px(x, y) == pytest.approx((u, v), abs=1e-6)
    # and the corners land on the tank's corners
    assert cal.px_to_cm(870.0, 930.0) == pytest.approx((50, -50), abs=1e-6)
    # cm -> px -> cm
    for x, y in [(0, 0), (-49, 12), (33.3, -44.4)]:
        assert cal.px_to_cm(*cal.cm_to_px(x, y)) == pytest.approx((x, y), abs=1e-9)


def test_renderer_corners_calibrate_to_the_renderer_mapping():
    cfg = TanksideConfig()
    cam = CameraRenderer(cfg.camera, cfg.tank, resolution_px=512, seed=0)
    cal = Calibration(cam.tank_corners_px())
    for x, y in [(0, 0), (20, -30), (-45, 45)]:
        assert cal.cm_to_px(x, y) == pytest.approx(cam.world_to_px(x, y), abs=1e-6)
    assert cal.as_text().count(";") == 3
