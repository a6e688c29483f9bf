"""Tank geometry (docs/method.md §1-2) against hand-worked values."""

import math

import pytest

from controller.config import ProtocolConfig, TankConfig
from controller.geometry import Tank, milling_centre, wrap_angle


@pytest.fixture
def tank():
    return Tank.from_config(TankConfig())


def test_walls(tank):
    assert tank.wall_distance(0, 0) == 50
    assert tank.wall_distance(45, -10) == 5
    assert tank.wall_distance(60, 0) == -10
    assert tank.clamp(60, -70, margin_cm=5) == (45, -45)


def test_start_box_bottom_left(tank):
    # Legs of 19 cm from (-50, -50): the hypotenuse runs from (-31, -50) to (-50, -31).
    assert tank.in_box(-45, -45)
    assert not tank.in_box(-35, -35)  # u + v = 30 > 19
    assert tank.door == (-40.5, -40.5)
    # Depth at the corner: 19 / sqrt(2) = 13.435 cm from the hypotenuse.
    assert tank.box_depth(-50, -50) == pytest.approx(19 / math.sqrt(2))
    assert tank.box_depth(*tank.door) == pytest.approx(0)


def test_other_corner():
    t = Tank.from_config(TankConfig(start_box_corner="top_right"))
    assert t.in_box(45, 45) and not t.in_box(-45, -45)
    assert t.door == (40.5, 40.5)
    nx, ny = t.door_normal
    assert nx < 0 and ny < 0


def test_milling_centre_is_15_cm_in_front_of_the_door(tank):
    cx, cy = milling_centre(tank, ProtocolConfig())
    # door (-40.5, -40.5) + 15 * (1, 1)/sqrt(2) = -40.5 + 10.607
    assert cx == pytest.approx(-29.893, abs=1e-3) and cy == pytest.approx(cx)


def test_corner_targets_clockwise(tank):
    c = tank.corner_targets(10)
    assert c == [(40, 40), (40, -40), (-40, -40), (-40, 40)]
    # Clockwise seen from above with y up: the signed area (shoelace) is negative.
    area = sum(x1 * y2 - x2 * y1 for (x1, y1), (x2, y2) in zip(c, c[1:] + c[:1]))
    assert area < 0


def test_wrap_angle():
    assert wrap_angle(3 * math.pi / 2) == pytest.approx(-math.pi / 2)
    assert wrap_angle(-math.pi / 4) == pytest.approx(-math.pi / 4)
