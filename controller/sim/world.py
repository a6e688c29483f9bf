"""The simulated tank (controller.world.World): guppies of docs/method.md §11 and the differential-drive robot of docs/method.md §7.

    w = SimulatedWorld(cfg, rng, n_fish=1, with_robot=True, fish_in_box=True)
    w.command(target_cm, speed_cap_cm_s); w.advance(); obs = w.observe()

The observation is the truth (``truth_fish`` / ``truth_robot`` set too); the camera renderer
(controller.sim.camera) reads ``box_present``, ``lid_present``, ``door_open``, ``fish_body_lengths_cm`` and
the poses to draw a frame instead. Deterministic given the Generator: the population is drawn from it first,
then the start poses, then every later random number in blocks.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from controller.config import TanksideConfig
from controller.geometry import Tank, milling_centre
from controller.robot.simulated import RS_HEADING, RS_X, RS_Y, SimulatedRobot
from controller.sim.draws import Draws
from controller.sim.guppy import SimulatedGuppy
from controller.sim.hard_core import separate_bodies
from controller.sim.population import GuppyTraits, draw_population
from controller.sim.start_box import StartBox
from controller.world import Observation, Pose


class BodyContactParams(NamedTuple):
    """The world's body contacts (controller.sim.hard_core): the robot's hard core (radius and half length of
    its capsule, cm) and the largest push per step (cm)."""

    robot_core_r: float
    robot_core_half: float
    max_push_cm: float


class SimulatedWorld:
    """Simulated fish and robot behind the World interface (one ``advance`` = one control step).
    Its observations are the truth: no camera, no link, no latency, no tracking to report."""

    provides_truth = True
    has_camera = False
    last_frame = None
    frame_buffers = None  # no camera: nothing to write frames into

    def __init__(self, cfg: TanksideConfig, rng: np.random.Generator, n_fish: int = 1, with_robot: bool = True,
                 fish_in_box: bool = True, traits: list[GuppyTraits] | None = None,
                 robot_start: tuple[float, float, float] | None = None) -> None:
        """``traits`` fixes the fish (else drawn from ``rng``); ``robot_start`` (x_cm, y_cm, heading_rad)
        replaces the default start on the milling circle (tests, scripted approaches)."""
        if n_fish < 0:
            raise ValueError("n_fish must be >= 0")
        self.cfg = cfg
        self.dt_s = cfg.dt_s
        self.n_fish = int(n_fish)
        self.has_robot = bool(with_robot)
        self.tank = Tank.from_config(cfg.tank)
        self.t_s = 0.0
        self.step_index = 0
        self._box = StartBox(box_present=bool(fish_in_box))
        self.traits = list(traits) if traits is not None else draw_population(cfg.guppy, rng, self.n_fish)
        if len(self.traits) != self.n_fish:
            raise ValueError("traits must have one entry per fish")
        draws = Draws(rng)
        self.fish: list[SimulatedGuppy] = []
        placed: list[tuple[float, float, float]] = []
        for tr in self.traits:
            # bodies do not overlap: a start position within a body length of another fish is drawn again
            for _ in range(50):
                x, y = self._start_position(rng, fish_in_box, tr.body_length_cm)
                if all(math.hypot(x - px, y - py) >= 0.5 * (tr.body_length_cm + pl) for px, py, pl in placed):
                    break
            placed.append((x, y, tr.body_length_cm))
            h = float(rng.uniform(-math.pi, math.pi))
            self.fish.append(SimulatedGuppy(cfg, tr, draws, self.tank, self._box, x, y, h, in_box=fish_in_box))
        for f in self.fish:
            f.school = self.fish
        self.fish_body_lengths_cm = [f.body_length_cm for f in self.fish]
        self.robot: SimulatedRobot | None = None
        if self.has_robot:
            cx, cy = milling_centre(self.tank, cfg.protocol)
            r = 0.5 * cfg.protocol.milling_diameter_cm
            # on the circle, on the far side from the door, heading along the circle (counter-clockwise)
            nx, ny = self.tank.door_normal
            x, y = cx + r * nx, cy + r * ny
            h = math.atan2(nx, -ny)
            if robot_start is not None:
                x, y, h = robot_start
            self.robot = SimulatedRobot(cfg, self.tank, x, y, h)
        g = cfg.guppy
        r_core = 0.5 * g.contact_distance_cm * cfg.robot.body_length_cm / g.body_length_cm
        self._robot_core = (r_core, max(0.0, 0.5 * cfg.robot.body_length_cm - r_core))
        self._contacts = self.n_fish > 1 or (self.has_robot and self.n_fish > 0)
        self.contacts = 0  # body-body contacts resolved by the hard core so far
        self._contact_passes = 2
        self._max_push_cm = g.contact_push_speed_cm_s * cfg.dt_s
        self._rx_prev = self.robot.x_cm if self.robot else 0.0
        self._ry_prev = self.robot.y_cm if self.robot else 0.0

    def contact_params(self) -> BodyContactParams:
        """The robot's hard core and the largest contact push per step as one typed record (what the
        compiled engine takes)."""
        r_core, r_half = self._robot_core
        return BodyContactParams(robot_core_r=float(r_core), robot_core_half=float(r_half),
                                 max_push_cm=float(self._max_push_cm))

    @property
    def robot_previous_cm(self) -> tuple[float, float]:
        """The robot's position at the previous step (its velocity for the fish is the difference), cm."""
        return self._rx_prev, self._ry_prev

    def _start_position(self, rng: np.random.Generator, in_box: bool, body_cm: float) -> tuple[float, float]:
        tank = self.tank
        margin = max(self.cfg.guppy.wall_clearance_cm, 0.5 * body_cm)
        if in_box:
            # uniform in the triangle, kept away from its sides
            while True:
                u, v = rng.uniform(margin, tank.box_leg_cm - margin, size=2)
                if u + v < tank.box_leg_cm - 2.0 * margin:
                    break
            return (tank.box_corner[0] + tank.sx * u, tank.box_corner[1] + tank.sy * v)
        lx = tank.half_width_cm - margin
        ly = tank.half_height_cm - margin
        return (float(rng.uniform(-lx, lx)), float(rng.uniform(-ly, ly)))

    # -- read-only state for the renderer and the loop ---------------------------------------------
    @property
    def box_present(self) -> bool:
        return self._box.box_present

    @property
    def lid_present(self) -> bool:
        return self._box.lid_present

    @property
    def door_open(self) -> bool:
        return self._box.door_open

    # -- World interface ------------------------------------------------------------------------------
    def observe(self) -> Observation:
        fish = [Pose(f.x_cm, f.y_cm, f.body_heading_rad) for f in self.fish]
        rob = self.robot
        if rob is not None:
            s = rob.state  # layout RS_* (SimulatedRobot: its x_cm, y_cm, heading_rad)
            robot = Pose(s[RS_X], s[RS_Y], s[RS_HEADING])
        else:
            robot = None
        return Observation(self.t_s, fish, robot, 1.0, list(fish), robot, [1.0] * len(fish))

    def command(self, target_cm: tuple[float, float] | None, speed_cap_cm_s: float) -> None:
        if self.robot is not None:
            self.robot.send(target_cm, speed_cap_cm_s)

    def advance(self) -> None:
        rob = self.robot
        if rob is not None:
            rob.step()
            s = rob.state
            rx, ry, rh = s[RS_X], s[RS_Y], s[RS_HEADING]
            inv_dt = 1.0 / self.dt_s
            rvx = (rx - self._rx_prev) * inv_dt
            rvy = (ry - self._ry_prev) * inv_dt
            self._rx_prev, self._ry_prev = rx, ry
            for f in self.fish:
                f.step(True, rx, ry, rvx, rvy, rh)
            if self._contacts:
                self._separate((rx, ry, rh))
        else:
            for f in self.fish:
                f.step(False, 0.0, 0.0, 0.0, 0.0, 0.0)
            if self._contacts:
                self._separate(None)
        self.step_index += 1
        self.t_s = self.step_index * self.dt_s

    def _separate(self, robot_xyh) -> None:
        """The hard core: a few passes of separate_bodies (a push can cause another contact in a crowd)."""
        for _ in range(self._contact_passes):
            n = separate_bodies(self.fish, robot_xyh, self._robot_core, self._max_push_cm)
            self.contacts += n
            if n == 0:
                break

    def set_door_open(self, is_open: bool) -> None:
        self._box.door_open = bool(is_open)

    def remove_lid(self) -> None:
        self._box.lid_present = False

    def remove_box(self) -> None:
        box = self._box
        box.box_present = False
        box.lid_present = False
        box.door_open = False
        for f in self.fish:
            if f.in_box:
                f.in_box = False
                if f.free_since_s is None:
                    f.free_since_s = f.t_s

    def link_state(self) -> None:
        return None

    def latency(self) -> None:
        return None

    def tracking_state(self) -> None:
        return None

    def close(self) -> None:
        if self.robot is not None:
            self.robot.close()
