"""The start box for the simulated guppy (docs/method.md §2, §11; docs/guppy-model.md "Walls and the start box").

:class:`StartBox` is the box as the world sets it (present, door, lid), shared by the world and its fish.
:class:`StartBoxSides` is the collaborator of :class:`controller.sim.guppy.SimulatedGuppy` that meets the box: its
hypotenuse is a wall from both sides, crossed only through the open door by a fish that has decided to
leave (the exit hazard), never back in. Distances in cm, times in s.
"""

from __future__ import annotations

import math

from controller.rules import rule
from controller.sim.guppy_formulas import wall_turn_rad, wrap
from controller.sim.guppy_records import GuppyParams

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
    """The guppy and the start box: the box's wall, the door, the decision to leave. A collaborator of
    SimulatedGuppy, given explicit references: the typed parameters ``p``, the box as the world sets it
    (:class:`StartBox`), the fish whose state it reads (pose, ``t_s``, ``last_kick_t``) and writes
    (``in_box``, ``free_since_s``, ``exiting_until``, ``resting``, ``speed_cm_s`` when blocked), and its
    draws."""

    __slots__ = ("p", "box", "fish", "draws")

    def __init__(self, p: GuppyParams, box: StartBox, fish, draws) -> None:
        self.p = p
        self.box = box
        self.fish = fish
        self.draws = draws

    def exit_hazard_per_s(self, has_robot: bool, rx: float, ry: float) -> float:
        """Rate (1/s) of deciding to leave the open box (the rule :func:`exit_hazard_per_s`); 0 while the door
        is closed."""
        box = self.box
        if not (box.box_present and box.door_open and self.fish.in_box):
            return 0.0
        p = self.p
        return exit_hazard_per_s(p.emerge_rate, p.lid_urge, p.emerge_pull, p.interest0, p.emerge_range,
                                 p.door_x, p.door_y, box.lid_present, has_robot, rx, ry)

    def leave_the_box(self, turn: float, v0: float, has_robot: bool, rx: float, ry: float,
                      t: float) -> tuple[float, float]:
        """At a kick inside the open box: a fish that has decided to leave steers to a point beyond the door
        and kicks at least its usual speed; otherwise it may decide now (the exit hazard)."""
        p = self.p
        f = self.fish
        if t < f.exiting_until:
            bearing = math.atan2(p.exit_y - f.y_cm, p.exit_x - f.x_cm)
            turn = (1.0 - p.door_steer) * turn + p.door_steer * wrap(bearing - f.heading_rad)
            if v0 < p.v_kick:
                v0 = p.v_kick
            f.resting = False
        elif self.draws.uniform() < self.exit_hazard_per_s(has_robot, rx, ry) * (t - f.last_kick_t):
            f.exiting_until = t + p.patience
        return turn, v0

    def box_wall_term(self, x: float, y: float, h: float, reach: float, turn: float,
                      rmin: float) -> tuple[float, float]:
        """The hypotenuse's wall term added to ``turn`` (and the minimum wall distance), except at the door
        of a fish on its way out."""
        p = self.p
        return box_wall_term(p.bcx, p.bcy, p.bsx, p.bsy, p.leg, p.door_half, p.gw, p.lw, p.ew, self.box.door_open,
                             self.fish.t_s < self.fish.exiting_until, x, y, h, reach, turn, rmin)

    def keep_to_own_side(self, nx: float, ny: float) -> tuple[float, float] | None:
        """A contact push must not cross the box's wall: back onto the fish's side of the hypotenuse (the push
        slides along it), then clear of it. None when the push cannot stay on this side."""
        p = self.p
        ok, nx, ny = keep_to_own_side(p.bcx, p.bcy, p.bsx, p.bsy, p.leg, p.lim_x, p.lim_y, self.fish.in_box,
                                      nx, ny)
        return self.box_clear(nx, ny) if ok else None

    def box_clear(self, x: float, y: float) -> tuple[float, float]:
        """The box's hypotenuse keeps ``wall_clearance_cm`` from the fish's centre (rule :func:`box_clear_cm`)."""
        p = self.p
        return box_clear_cm(p.bcx, p.bcy, p.bsx, p.bsy, p.leg, p.box_clear_cm, p.door_open_half, p.lim_x,
                            p.lim_y, self.fish.in_box, self.box.door_open, x, y)

    def box_collide(self, x: float, y: float, nx: float, ny: float, h: float) -> tuple[float, float, float]:
        """A step from (x, y) to (nx, ny) that crosses the hypotenuse: through the open door for a fish on its
        way out (it is free from now on), else blocked, sliding along the wall at half speed."""
        p = self.p
        f = self.fish
        outcome, nx, ny, h, inside = box_crossing(p.bcx, p.bcy, p.bsx, p.bsy, p.leg, p.door_half, p.lim_x,
                                                  p.lim_y, self.box.door_open, f.in_box, f.t_s < f.exiting_until,
                                                  x, y, nx, ny, h)
        if outcome == BOX_THROUGH_DOOR:
            f.in_box = inside
            if not inside and f.free_since_s is None:
                f.free_since_s = f.t_s
        elif outcome == BOX_BLOCKED:
            f.speed_cm_s *= 0.5
        return nx, ny, h
