"""The start box for the simulated guppy (docs/method.md §2, §11; docs/guppy-model.md "Walls and the start box").

:class:`StartBox` is the box as the world sets it (present, door, lid), shared by the world and its fish.
:class:`StartBoxSides` is the part of :class:`controller.sim.guppy.SimulatedGuppy` that meets the box: its
hypotenuse is a wall from both sides, crossed only through the open door by a fish that has decided to
leave (the exit hazard), never back in. Distances in cm, times in s.
"""

from __future__ import annotations

import math

from controller.geometry import Tank
from controller.rules import rule
from controller.sim.guppy_formulas import wall_turn_rad, wrap
from controller.sim.population import GuppyTraits

_SQRT_HALF = math.sqrt(0.5)


@rule
def box_clear_cm(corner_x: float, corner_y: float, sx: float, sy: float, leg_cm: float, clear_cm: float,
                 door_open_half_cm: float, lim_x_cm: float, lim_y_cm: float, in_box: bool, door_open: bool,
                 x: float, y: float) -> tuple[float, float]:
    """The box's hypotenuse is a wall too: the centre keeps ``clear_cm`` from it on the fish's side (the body
    does not lie over the wall), except in the open doorway; then within the tank limits."""
    u = (x - corner_x) * sx
    v = (y - corner_y) * sy
    depth = (leg_cm - u - v) * _SQRT_HALF  # > 0 inside
    if in_box:
        if depth >= clear_cm:
            return x, y
        shift = depth - clear_cm  # < 0: move inwards
    else:
        if depth <= -clear_cm:
            return x, y
        shift = depth + clear_cm  # > 0: move outwards
    if door_open and abs(u - v) * _SQRT_HALF < door_open_half_cm:
        return x, y
    x += shift * sx * _SQRT_HALF
    y += shift * sy * _SQRT_HALF
    x = lim_x_cm if x > lim_x_cm else (-lim_x_cm if x < -lim_x_cm else x)
    y = lim_y_cm if y > lim_y_cm else (-lim_y_cm if y < -lim_y_cm else y)
    return x, y


# box_crossing's outcomes
BOX_NOT_CROSSED, BOX_THROUGH_DOOR, BOX_BLOCKED = 0, 1, 2


@rule
def box_crossing(corner_x: float, corner_y: float, sx: float, sy: float, leg_cm: float, door_half_cm: float,
                 lim_x_cm: float, lim_y_cm: float, door_open: bool, in_box: bool, leaving: bool, x: float, y: float,
                 nx: float, ny: float, h: float):
    """A step from (x, y) to (nx, ny) that crosses the hypotenuse: through the open door for a fish on its way
    out (``leaving``), else blocked, sliding along the wall. Returns (outcome BOX_*, nx, ny, heading, inside
    after the step)."""
    nu = (nx - corner_x) * sx
    nv = (ny - corner_y) * sy
    new_inside = nu + nv < leg_cm
    if new_inside == in_box:
        return BOX_NOT_CROSSED, nx, ny, h, in_box
    # crossing the hypotenuse: only through the open door (where the step crosses the line)
    u = (x - corner_x) * sx
    v = (y - corner_y) * sy
    d_old = leg_cm - u - v
    d_new = leg_cm - nu - nv
    frac = d_old / (d_old - d_new) if d_old != d_new else 0.0
    along = (u - v + frac * ((nu - u) - (nv - v))) * _SQRT_HALF
    # out only while the fish has decided to leave (a shy fish does not slip out by chance); back in: never
    if door_open and in_box and leaving and abs(along) < door_half_cm:
        return BOX_THROUGH_DOOR, nx, ny, h, new_inside
    # blocked: stay and slide along the hypotenuse (direction (sx, -sy) / sqrt 2 or its opposite)
    tx = sx * _SQRT_HALF
    ty = -sy * _SQRT_HALF
    if math.cos(h) * tx + math.sin(h) * ty < 0.0:
        tx = -tx
        ty = -ty
    # at the acute corners of the triangle the slide would run into a tank wall: slide the other way
    if abs(x + tx) > lim_x_cm or abs(y + ty) > lim_y_cm:
        tx = -tx
        ty = -ty
    return BOX_BLOCKED, x, y, math.atan2(ty, tx), in_box


@rule
def box_wall_term(corner_x: float, corner_y: float, sx: float, sy: float, leg_cm: float, door_half_cm: float,
                  gamma: float, length_cm: float, epsilon: float, door_open: bool, leaving: bool, x: float,
                  y: float, h: float, reach_cm: float, turn: float, rmin: float) -> tuple[float, float]:
    """The hypotenuse's wall term added to ``turn`` (and the minimum wall distance), except at the door of a
    fish on its way out (``leaving``)."""
    u = (x - corner_x) * sx
    v = (y - corner_y) * sy
    depth = (leg_cm - u - v) * _SQRT_HALF  # > 0 inside
    r = abs(depth)
    at_door = door_open and leaving and abs(u - v) * _SQRT_HALF < door_half_cm + 1.0
    if r < reach_cm and not at_door:
        # direction towards the hypotenuse: out of the box (sx, sy) from inside, the opposite outside
        wdir = math.atan2(sy, sx) if depth > 0.0 else math.atan2(-sy, -sx)
        turn += wall_turn_rad(gamma, length_cm, epsilon, r, wrap(h - wdir))
        if r < rmin:
            rmin = r
    return turn, rmin


@rule
def keep_to_own_side(corner_x: float, corner_y: float, sx: float, sy: float, leg_cm: float, lim_x_cm: float,
                     lim_y_cm: float, in_box: bool, nx: float, ny: float) -> tuple[bool, float, float]:
    """A contact push must not cross the box's wall: back onto the fish's side of the hypotenuse (the push
    slides along it). Returns (whether the push can stay on this side, nx, ny)."""
    excess = (nx - corner_x) * sx + (ny - corner_y) * sy - leg_cm  # u + v - leg, < 0 inside
    if (excess < 0.0) != in_box:
        # back onto this side of the hypotenuse along its normal (sx, sy) / sqrt 2
        back = excess + (1e-6 if in_box else -1e-6)
        nx -= 0.5 * back * sx
        ny -= 0.5 * back * sy
        nx = lim_x_cm if nx > lim_x_cm else (-lim_x_cm if nx < -lim_x_cm else nx)
        ny = lim_y_cm if ny > lim_y_cm else (-lim_y_cm if ny < -lim_y_cm else ny)
        if ((nx - corner_x) * sx + (ny - corner_y) * sy < leg_cm) != in_box:
            return False, nx, ny
    return True, nx, ny


@rule
def exit_hazard_per_s(emerge_rate_per_s: float, lid_urge: float, pull: float, interest0: float, range_cm: float,
                      door_x: float, door_y: float, lid_present: bool, has_robot: bool, rx: float,
                      ry: float) -> float:
    """docs/method.md §11: the rate (1/s) of deciding to leave the open box: emergence_rate * drive * (lid_urge
    once the lid is off) * (1 + pull * interest0 * exp(-(d_replica_door / range)^2))."""
    rate = emerge_rate_per_s * (1.0 if lid_present else lid_urge)
    if has_robot:
        ddx = rx - door_x
        ddy = ry - door_y
        near = math.exp(-(ddx * ddx + ddy * ddy) / (range_cm * range_cm))
        rate *= 1.0 + pull * interest0 * near
    return rate


class StartBox:
    """The start box as the world sets it; shared by the world and its fish."""

    __slots__ = ("box_present", "door_open", "lid_present")

    def __init__(self, box_present: bool) -> None:
        self.box_present = box_present
        self.door_open = False
        self.lid_present = box_present


class StartBoxSides:
    """The guppy and the start box: the box's wall, the door, the decision to leave.

    Part of SimulatedGuppy (uses its pose, ``t_s``, ``_box``, the tank limits ``_lim_x`` / ``_lim_y``, the
    kick speed ``_v_kick`` and ``_last_kick_t``)."""

    def _init_start_box(self, g, traits: GuppyTraits, tank: Tank, in_box: bool) -> None:
        self._bcx, self._bcy = tank.box_corner
        self._bsx, self._bsy = tank.sx, tank.sy
        self._leg = tank.box_leg_cm
        # the fish's centre must pass the door posts by half its body width
        self._door_half = 0.5 * tank.door_width_cm - 0.5 * g.body_width_ratio * traits.body_length_cm
        self._door_x, self._door_y = tank.door
        self._door_open_half = 0.5 * tank.door_width_cm
        self._box_clear_cm = g.wall_clearance_cm
        nx, ny = tank.door_normal
        out = traits.body_length_cm  # a leaving fish aims one body length beyond the door (docs/method.md §2)
        self._exit_x, self._exit_y = self._door_x + out * nx, self._door_y + out * ny
        self._emerge_rate = g.emergence_rate_per_s * traits.emergence_drive
        self._emerge_pull = g.emergence_replica_pull
        self._emerge_range = g.emergence_replica_range_cm
        self._lid_urge = g.lid_urge_factor
        self._patience = g.exit_patience_s
        self._door_steer = g.door_steer
        # state
        self.in_box = bool(in_box)
        self.free_since_s = None if in_box else 0.0
        self._exiting_until = -1.0

    @property
    def start_box_present(self) -> bool:
        return self._box.box_present

    def exit_hazard_per_s(self, has_robot: bool, rx: float, ry: float) -> float:
        """Rate (1/s) of deciding to leave the open box (the rule :func:`exit_hazard_per_s`); 0 while the door
        is closed."""
        box = self._box
        if not (box.box_present and box.door_open and self.in_box):
            return 0.0
        return exit_hazard_per_s(self._emerge_rate, self._lid_urge, self._emerge_pull, self._interest0,
                                 self._emerge_range, self._door_x, self._door_y, box.lid_present, has_robot, rx, ry)

    def _leave_the_box(self, turn: float, v0: float, has_robot: bool, rx: float, ry: float,
                       t: float) -> tuple[float, float]:
        """At a kick inside the open box: a fish that has decided to leave steers to a point beyond the door
        and kicks at least its usual speed; otherwise it may decide now (the exit hazard)."""
        if t < self._exiting_until:
            bearing = math.atan2(self._exit_y - self.y_cm, self._exit_x - self.x_cm)
            turn = (1.0 - self._door_steer) * turn + self._door_steer * wrap(bearing - self.heading_rad)
            if v0 < self._v_kick:
                v0 = self._v_kick
            self.resting = False
        elif self._d.uniform() < self.exit_hazard_per_s(has_robot, rx, ry) * (t - self._last_kick_t):
            self._exiting_until = t + self._patience
        return turn, v0

    def _box_wall_term(self, x: float, y: float, h: float, reach: float, turn: float,
                       rmin: float) -> tuple[float, float]:
        """The hypotenuse's wall term added to ``turn`` (and the minimum wall distance), except at the door
        of a fish on its way out."""
        return box_wall_term(self._bcx, self._bcy, self._bsx, self._bsy, self._leg, self._door_half, self._gw,
                             self._lw, self._ew, self._box.door_open, self.t_s < self._exiting_until, x, y, h,
                             reach, turn, rmin)

    def _keep_to_own_side(self, nx: float, ny: float) -> tuple[float, float] | None:
        """A contact push must not cross the box's wall: back onto the fish's side of the hypotenuse (the push
        slides along it), then clear of it. None when the push cannot stay on this side."""
        ok, nx, ny = keep_to_own_side(self._bcx, self._bcy, self._bsx, self._bsy, self._leg, self._lim_x,
                                      self._lim_y, self.in_box, nx, ny)
        return self._box_clear(nx, ny) if ok else None

    def _box_clear(self, x: float, y: float) -> tuple[float, float]:
        """The box's hypotenuse keeps ``wall_clearance_cm`` from the fish's centre (rule :func:`box_clear_cm`)."""
        return box_clear_cm(self._bcx, self._bcy, self._bsx, self._bsy, self._leg, self._box_clear_cm,
                            self._door_open_half, self._lim_x, self._lim_y, self.in_box, self._box.door_open, x, y)

    def _box_collide(self, x: float, y: float, nx: float, ny: float, h: float) -> tuple[float, float, float]:
        """A step from (x, y) to (nx, ny) that crosses the hypotenuse: through the open door for a fish on its
        way out (it is free from now on), else blocked, sliding along the wall at half speed."""
        outcome, nx, ny, h, inside = box_crossing(self._bcx, self._bcy, self._bsx, self._bsy, self._leg,
                                                  self._door_half, self._lim_x, self._lim_y, self._box.door_open,
                                                  self.in_box, self.t_s < self._exiting_until, x, y, nx, ny, h)
        if outcome == BOX_THROUGH_DOOR:
            self.in_box = inside
            if not inside and self.free_since_s is None:
                self.free_since_s = self.t_s
        elif outcome == BOX_BLOCKED:
            self.speed_cm_s *= 0.5
        return nx, ny, h
