"""docs/method.md §2: milling in front of the start box's door.

The robot circles at 8 cm/s on a circle of 20 cm diameter centred 15 cm in front of the door (on the line
from the door to the tank centre; geometry.milling_centre). The target is the point a little ahead of the
robot's projection onto the circle (``lookahead_s`` of arc at milling speed), counter-clockwise.
"""

from __future__ import annotations

import math

from controller.rules import rule



@rule
def milling_target(rx: float, ry: float, cx: float, cy: float, radius_cm: float, lookahead_rad: float) -> tuple[float, float]:
    """The point on the circle (centre cx, cy) ``lookahead_rad`` counter-clockwise of the robot's angle."""
    theta = math.atan2(ry - cy, rx - cx) + lookahead_rad
    return (cx + radius_cm * math.cos(theta), cy + radius_cm * math.sin(theta))


@rule
def milling_lookahead_rad(speed_cm_s: float, lookahead_s: float, radius_cm: float) -> float:
    """Arc angle covered in ``lookahead_s`` at ``speed_cm_s`` on a circle of ``radius_cm``."""
    return speed_cm_s * lookahead_s / radius_cm
