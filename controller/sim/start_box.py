"""The start box for the simulated guppy (docs/method.md §2, §11; docs/guppy-model.md "Walls and the start box").

:class:`BoxState` is the box as the world sets it (present, door, lid), shared by the world and its fish.
:class:`StartBoxSides` is the part of :class:`controller.sim.guppy.SimulatedGuppy` that meets the box: its
hypotenuse is a wall from both sides, crossed only through the open door by a fish that has decided to
leave (the exit hazard), never back in. Distances in cm, times in s.
"""

from __future__ import annotations

import math

from controller.geometry import Tank
from controller.sim.guppy_formulas import wall_turn_rad, wrap
from controller.sim.population import GuppyTraits

_SQRT_HALF = math.sqrt(0.5)


class BoxState:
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
        """Rate (1/s) of deciding to leave the open box: emergence_rate * drive * (lid_urge once the lid is
        off) * (1 + pull * interest0 * exp(-(d_replica_door / range)^2)); 0 while the door is closed."""
        box = self._box
        if not (box.box_present and box.door_open and self.in_box):
            return 0.0
        rate = self._emerge_rate * (1.0 if box.lid_present else self._lid_urge)
        if has_robot:
            ddx, ddy = rx - self._door_x, ry - self._door_y
            near = math.exp(-(ddx * ddx + ddy * ddy) / (self._emerge_range * self._emerge_range))
            rate *= 1.0 + self._emerge_pull * self._interest0 * near
        return rate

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
        box = self._box
        sx, sy = self._bsx, self._bsy
        u = (x - self._bcx) * sx
        v = (y - self._bcy) * sy
        depth = (self._leg - u - v) * _SQRT_HALF  # > 0 inside
        r = abs(depth)
        at_door = (box.door_open and self.t_s < self._exiting_until
                   and abs(u - v) * _SQRT_HALF < self._door_half + 1.0)
        if r < reach and not at_door:
            # direction towards the hypotenuse: out of the box (sx, sy) from inside, the opposite outside
            wdir = math.atan2(sy, sx) if depth > 0.0 else math.atan2(-sy, -sx)
            turn += wall_turn_rad(self._gw, self._lw, self._ew, r, wrap(h - wdir))
            if r < rmin:
                rmin = r
        return turn, rmin

    def _keep_to_own_side(self, nx: float, ny: float) -> tuple[float, float] | None:
        """A contact push must not cross the box's wall: back onto the fish's side of the hypotenuse (the push
        slides along it), then clear of it. None when the push cannot stay on this side."""
        lx, ly = self._lim_x, self._lim_y
        sx, sy = self._bsx, self._bsy
        excess = (nx - self._bcx) * sx + (ny - self._bcy) * sy - self._leg  # u + v - leg, < 0 inside
        if (excess < 0.0) != self.in_box:
            # back onto this side of the hypotenuse along its normal (sx, sy) / sqrt 2
            back = excess + (1e-6 if self.in_box else -1e-6)
            nx -= 0.5 * back * sx
            ny -= 0.5 * back * sy
            nx = lx if nx > lx else (-lx if nx < -lx else nx)
            ny = ly if ny > ly else (-ly if ny < -ly else ny)
            if ((nx - self._bcx) * sx + (ny - self._bcy) * sy < self._leg) != self.in_box:
                return None
        return self._box_clear(nx, ny)

    def _box_clear(self, x: float, y: float) -> tuple[float, float]:
        """The box's hypotenuse is a wall too: the centre keeps ``wall_clearance_cm`` from it on the fish's
        side (the body does not lie over the wall), except in the open doorway."""
        sx, sy = self._bsx, self._bsy
        u = (x - self._bcx) * sx
        v = (y - self._bcy) * sy
        depth = (self._leg - u - v) * _SQRT_HALF  # > 0 inside
        c = self._box_clear_cm
        if self.in_box:
            if depth >= c:
                return x, y
            shift = depth - c  # < 0: move inwards
        else:
            if depth <= -c:
                return x, y
            shift = depth + c  # > 0: move outwards
        box = self._box
        if box.door_open and abs(u - v) * _SQRT_HALF < self._door_open_half:
            return x, y
        x += shift * sx * _SQRT_HALF
        y += shift * sy * _SQRT_HALF
        lx, ly = self._lim_x, self._lim_y
        x = lx if x > lx else (-lx if x < -lx else x)
        y = ly if y > ly else (-ly if y < -ly else y)
        return x, y

    def _box_collide(self, x: float, y: float, nx: float, ny: float, h: float) -> tuple[float, float, float]:
        """A step from (x, y) to (nx, ny) that crosses the hypotenuse: through the open door for a fish on its
        way out (it is free from now on), else blocked, sliding along the wall at half speed."""
        sx, sy = self._bsx, self._bsy
        leg = self._leg
        nu = (nx - self._bcx) * sx
        nv = (ny - self._bcy) * sy
        new_inside = nu + nv < leg
        if new_inside == self.in_box:
            return nx, ny, h
        # crossing the hypotenuse: only through the open door (where the step crosses the line)
        u = (x - self._bcx) * sx
        v = (y - self._bcy) * sy
        d_old = leg - u - v
        d_new = leg - nu - nv
        frac = d_old / (d_old - d_new) if d_old != d_new else 0.0
        along = (u - v + frac * ((nu - u) - (nv - v))) * _SQRT_HALF
        # out only while the fish has decided to leave (a shy fish does not slip out by chance); back in: never
        if self._box.door_open and self.in_box and self.t_s < self._exiting_until and abs(along) < self._door_half:
            self.in_box = new_inside
            if not new_inside and self.free_since_s is None:
                self.free_since_s = self.t_s
            return nx, ny, h
        # blocked: stay and slide along the hypotenuse (direction (sx, -sy) / sqrt 2 or its opposite)
        tx, ty = sx * _SQRT_HALF, -sy * _SQRT_HALF
        if math.cos(h) * tx + math.sin(h) * ty < 0.0:
            tx, ty = -tx, -ty
        # at the acute corners of the triangle the slide would run into a tank wall: slide the other way
        if abs(x + tx) > self._lim_x or abs(y + ty) > self._lim_y:
            tx, ty = -tx, -ty
        self.speed_cm_s *= 0.5
        return x, y, math.atan2(ty, tx)
