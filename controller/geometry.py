"""Tank geometry (docs/method.md §1-2): walls, the start box, its door and the milling circle.

World frame: cm, origin at the tank centre, x right, y up; angles in rad counter-clockwise from +x.
Plain floats on purpose: these functions run inside the 25 Hz loop, where numpy on 2-vectors is slower.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

from controller.config import ProtocolConfig, TankConfig
from controller.rules import layout, rule

_CORNER_SIGNS = {
    "bottom_left": (-1.0, -1.0),
    "bottom_right": (1.0, -1.0),
    "top_left": (-1.0, 1.0),
    "top_right": (1.0, 1.0),
}


@rule
def box_depth_cm(corner_x_cm: float, corner_y_cm: float, sx: float, sy: float, leg_cm: float, x_cm: float,
                 y_cm: float) -> float:
    """docs/method.md §2: signed distance (cm) of (x, y) from the start box's hypotenuse, positive inside: the
    triangle is {u >= 0, v >= 0, u + v <= leg} with u = (x - corner_x) sx, v = (y - corner_y) sy."""
    u = (x_cm - corner_x_cm) * sx
    v = (y_cm - corner_y_cm) * sy
    return (leg_cm - u - v) / math.sqrt(2.0)


@layout
class StartBoxParams(NamedTuple):
    """The start box as box_depth_cm takes it (Tank.start_box_params; the compiled engine's TrialParams has
    these fields): its corner (cm), the directions from it into the tank (+1 or -1) and its leg (cm)."""

    tank_bcx: float
    tank_bcy: float
    tank_sx: float
    tank_sy: float
    tank_leg: float


@dataclass(frozen=True)
class Tank:
    """The experimental area and the start box (a right triangle with its right angle in one corner)."""

    half_width_cm: float
    half_height_cm: float
    box_corner: tuple[float, float]
    box_leg_cm: float
    door_width_cm: float
    sx: float  # direction from the box corner into the tank along x (+1 or -1)
    sy: float

    @classmethod
    def from_config(cls, cfg: TankConfig) -> "Tank":
        sx, sy = _CORNER_SIGNS[cfg.start_box_corner]
        hw, hh = cfg.width_cm / 2, cfg.height_cm / 2
        return cls(hw, hh, (sx * hw, sy * hh), cfg.start_box_leg_cm, cfg.door_width_cm, -sx, -sy)

    # -- walls ---------------------------------------------------------------------------------------
    def wall_distance(self, x: float, y: float) -> float:
        """Distance (cm) to the nearest wall; negative outside the tank."""
        return min(self.half_width_cm - abs(x), self.half_height_cm - abs(y))

    def clamp(self, x: float, y: float, margin_cm: float = 0.0) -> tuple[float, float]:
        """The point moved inside the walls by at least ``margin_cm``."""
        lx, ly = self.half_width_cm - margin_cm, self.half_height_cm - margin_cm
        return (min(max(x, -lx), lx), min(max(y, -ly), ly))

    def inside(self, x: float, y: float) -> bool:
        return abs(x) <= self.half_width_cm and abs(y) <= self.half_height_cm

    # -- start box -----------------------------------------------------------------------------------
    def box_depth(self, x: float, y: float) -> float:
        """Signed distance (cm) from the box's hypotenuse, positive inside the triangle's side.

        The triangle is {u >= 0, v >= 0, u + v <= leg} with u, v measured from the box corner into
        the tank; the hypotenuse is the line u + v = leg.
        """
        return box_depth_cm(self.box_corner[0], self.box_corner[1], self.sx, self.sy, self.box_leg_cm, x, y)

    def start_box_params(self) -> StartBoxParams:
        """The start box's corner, sides and leg as one typed record (the arguments of box_depth_cm)."""
        return StartBoxParams(float(self.box_corner[0]), float(self.box_corner[1]), float(self.sx), float(self.sy),
                              float(self.box_leg_cm))

    def in_box(self, x: float, y: float) -> bool:
        return self.box_depth(x, y) > 0.0 and self.inside(x, y)

    @property
    def door(self) -> tuple[float, float]:
        """Centre of the door: the middle of the hypotenuse."""
        h = self.box_leg_cm / 2
        return (self.box_corner[0] + self.sx * h, self.box_corner[1] + self.sy * h)

    @property
    def door_normal(self) -> tuple[float, float]:
        """Unit vector out of the door, towards the tank centre."""
        r = 1 / math.sqrt(2.0)
        return (self.sx * r, self.sy * r)

    def box_triangle(self) -> tuple[tuple[float, float], tuple[float, float], tuple[float, float]]:
        cx, cy = self.box_corner
        return ((cx, cy), (cx + self.sx * self.box_leg_cm, cy), (cx, cy + self.sy * self.box_leg_cm))

    # -- lead corners (docs/method.md §6) -------------------------------------------------------------------------
    def corner_targets(self, inset_cm: float) -> list[tuple[float, float]]:
        """The four lead targets in clockwise order (seen from above, y up), starting top-right."""
        ax, ay = self.half_width_cm - inset_cm, self.half_height_cm - inset_cm
        return [(ax, ay), (ax, -ay), (-ax, -ay), (-ax, ay)]


def milling_centre(tank: Tank, protocol: ProtocolConfig) -> tuple[float, float]:
    """docs/method.md §2: the milling circle's centre lies in front of the door, on the line door -> tank centre."""
    dx, dy = tank.door
    nx, ny = tank.door_normal
    d = protocol.milling_centre_from_door_cm
    return (dx + nx * d, dy + ny * d)


def wrap_angle(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi
