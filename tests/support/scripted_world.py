"""A scripted world for timeline tests: the fish follows a given path, the robot moves straight to its
target at the commanded speed. It implements controller.world.World like the simulated and real tanks;
what the fish does is chosen by the test instead of by the guppy model."""

from __future__ import annotations

import math
from collections.abc import Callable

from controller.world import Observation, Pose


class ScriptedWorld:
    provides_truth = True  # its poses are the script's, the truth
    has_camera = False
    frame_buffers = None
    last_frame = None

    def __init__(self, fish_path: Callable[[float, "ScriptedWorld"], tuple[float, float]], dt_s: float = 0.04,
                 robot_start=(-25.0, -25.0), with_robot: bool = True):
        self.dt_s = dt_s
        self.n_fish = 1
        self.has_robot = with_robot
        self.fish_path = fish_path
        self.t_s = 0.0
        self.robot = Pose(robot_start[0], robot_start[1], 0.0) if with_robot else None
        self.target = None
        self.cap = 0.0
        self.door_open = False
        self.lid_present = True
        self.box_present = True
        self.log: list[tuple[float, str]] = []
        self._prev = fish_path(0.0, self)

    def observe(self) -> Observation:
        x, y = self.fish_path(self.t_s, self)
        heading = math.atan2(y - self._prev[1], x - self._prev[0]) if (x, y) != self._prev else 0.0
        self._prev = (x, y)
        fish = Pose(x, y, heading)
        robot = Pose(self.robot.x_cm, self.robot.y_cm, self.robot.heading_rad) if self.robot else None
        return Observation(self.t_s, [fish], robot, truth_fish=[fish], truth_robot=robot)

    def command(self, target_cm, speed_cap_cm_s):
        self.target, self.cap = target_cm, speed_cap_cm_s

    def advance(self):
        if self.robot is not None and self.target is not None:
            dx, dy = self.target[0] - self.robot.x_cm, self.target[1] - self.robot.y_cm
            dist = math.hypot(dx, dy)
            step = min(dist, self.cap * self.dt_s)
            if dist > 1e-9:
                self.robot = Pose(self.robot.x_cm + dx / dist * step, self.robot.y_cm + dy / dist * step,
                                  math.atan2(dy, dx))
        self.t_s += self.dt_s

    def set_door_open(self, is_open):
        self.door_open = is_open
        self.log.append((self.t_s, f"door {'open' if is_open else 'closed'}"))

    def remove_lid(self):
        self.lid_present = False
        self.log.append((self.t_s, "lid removed"))

    def remove_box(self):
        self.box_present = False
        self.log.append((self.t_s, "box removed"))

    def link_state(self):
        return None

    def latency(self):
        return None

    def tracking_state(self):
        return None

    def close(self):
        pass
