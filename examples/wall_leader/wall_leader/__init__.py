"""An example plug-in leader for Tankside (docs/leaders.md): drive along the walls and wait for the fish.

The robot drives clockwise along the walls, ``wall_inset_cm`` inside them, in steps of ``step_cm``; when the
fish is farther than ``wait_beyond_cm`` it stops and waits (phase "approach": it is not leading), and while
the fish keeps up it drives on (phase "lead", where the analysis counts follow episodes).
"""

from __future__ import annotations

import math

from controller.leaders import Command, LeaderObservation

__version__ = "0.1.0"


def next_wall_point(x_cm: float, y_cm: float, half_w_cm: float, half_h_cm: float, step_cm: float) -> tuple[float, float]:
    """The point ``step_cm`` further clockwise (seen from above, y up) along the rectangle of half sizes
    ``half_w_cm`` x ``half_h_cm``, from the point of it nearest to (x_cm, y_cm)."""
    # nearest point of the rectangle's outline
    px = min(max(x_cm, -half_w_cm), half_w_cm)
    py = min(max(y_cm, -half_h_cm), half_h_cm)
    gaps = {"left": px + half_w_cm, "right": half_w_cm - px, "bottom": py + half_h_cm, "top": half_h_cm - py}
    side = min(gaps, key=gaps.get)
    left = step_cm
    for _ in range(5):
        if side == "top":  # clockwise along the top: +x
            px, py = -half_w_cm if px < -half_w_cm else px, half_h_cm
            room = half_w_cm - px
            if left <= room:
                return px + left, py
            left -= room
            px, side = half_w_cm, "right"
        elif side == "right":  # down
            px = half_w_cm
            room = py + half_h_cm
            if left <= room:
                return px, py - left
            left -= room
            py, side = -half_h_cm, "bottom"
        elif side == "bottom":  # -x
            py = -half_h_cm
            room = px + half_w_cm
            if left <= room:
                return px - left, py
            left -= room
            px, side = -half_w_cm, "left"
        else:  # left: up
            px = -half_w_cm
            room = half_h_cm - py
            if left <= room:
                return px, py + left
            left -= room
            py, side = half_h_cm, "top"
    return px, py


class WallLeader:
    """Drive clockwise along the walls; wait while the fish is far behind."""

    name = "wall"
    version = __version__

    def __init__(self, wall_inset_cm: float = 10.0, step_cm: float = 8.0, wait_beyond_cm: float = 25.0,
                 speed_cm_s: float = 15.0) -> None:
        self.wall_inset_cm = wall_inset_cm
        self.step_cm = step_cm
        self.wait_beyond_cm = wait_beyond_cm
        self.speed_cm_s = speed_cm_s

    def reset(self, seed: int) -> None:
        pass  # no state between steps

    def step(self, obs: LeaderObservation) -> Command:
        if obs.robot_xy_cm is None:
            return Command(None, "idle")
        rx, ry = obs.robot_xy_cm
        if obs.fish_xy_cm is None or math.dist(obs.fish_xy_cm, obs.robot_xy_cm) > self.wait_beyond_cm:
            return Command((rx, ry), "approach", speed_cap_cm_s=0.0)  # wait for the fish where we are
        hw = obs.tank_half_width_cm - self.wall_inset_cm
        hh = obs.tank_half_height_cm - self.wall_inset_cm
        return Command(next_wall_point(rx, ry, hw, hh, self.step_cm), "lead", speed_cap_cm_s=self.speed_cm_s)
