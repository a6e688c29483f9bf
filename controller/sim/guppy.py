"""The simulated guppy (docs/method.md §11): burst-and-coast swimming, walls, start box, replica, avoidance, groups.

Every control step (cheap, plain floats): the speed coasts down (exp(-dt / coast_decay_s)), the heading turns
by the current kick's spread turn, the body axis wobbles about it (the reported heading), the fish moves, and
walls and the start box stop it. The robot's approach feeds the personal zone (gym-guppy: x zone_grow per
step while the robot is inside and coming closer, x zone_shrink otherwise) and an escape hazard. At a kick
(every tau s, Calovi et al. 2018) the heavier work is done: pauses, the heading change = wall term + noise +
thigmotaxis + fish-fish attraction and alignment + the replica terms + the door term while leaving the box,
and the kick speed (with speed matching in groups, catching up while following, swimming off while keeping
away). The full description with every parameter's source: docs/guppy-model.md.

Formulas (gains in cfg.guppy):

- kick duration  tau = tau_min - (tau_mean - tau_min) / 2 * ln(u1 u2)                    (Calovi 2018)
- wall term      gamma_w * exp(-(r_w / l_w)^2) * sin(theta_w) * (1 + eps_w cos 2 theta_w), summed over the
                 walls; theta_w = heading - direction to the wall                          (Calovi 2018)
- noise          gamma_R * (1 - alpha * f_w(r_w,min)) * N(0, 1)                            (Calovi 2018)
- attraction     gamma_a * (d - d0) / d0 / (1 + (d / l_a)^2) * sin(psi)     psi = bearing of the other fish
- alignment      gamma_al * exp(-(d / l_al)^2) * sin(phi_j - phi)
- replica        the same two forms towards the robot: full strength in a following bout (which starts at
                 a rate x interest_now and ends at a rate x (1 - interest_now)), otherwise a weak pull from
                 afar and a push away inside follow_distance + keep_away * (1 - interest_now)
- interest_now   interest0 * (floor + (1 - floor) exp(-t_free / habituation_s)) * (1 - wariness)
- escape hazard  rate * closeness^2 * max(0, u - tolerance) / speed_scale * directness^k * (z / z0)
                 * (1 + sens * wariness)  + zone_rate * directness (robot inside the personal zone)
                 u = robot speed towards the fish, directness = u / |v_robot|, closeness = 1 - d / range.
"""

from __future__ import annotations

import math

from controller.config import TanksideConfig
from controller.geometry import Tank
from controller.sim.draws import Draws
from controller.sim.guppy_formulas import (
    alignment_turn_rad,
    attraction_turn_rad,
    escape_hazard_per_s,
    kick_duration_s,
    repulsion_turn_rad,
    wall_turn_rad,
    wrap,
)
from controller.sim.population import GuppyTraits

_PI = math.pi
_TWO_PI = 2.0 * math.pi
_SQRT_HALF = math.sqrt(0.5)


class BoxState:
    """The start box as the world sets it; shared by the world and its fish."""

    __slots__ = ("box_present", "door_open", "lid_present")

    def __init__(self, box_present: bool) -> None:
        self.box_present = box_present
        self.door_open = False
        self.lid_present = box_present


class SimulatedGuppy:
    """One simulated fish. The world calls :meth:`step` once per control step."""

    def __init__(self, cfg: TanksideConfig, traits: GuppyTraits, draws: Draws, tank: Tank, box: BoxState,
                 x_cm: float, y_cm: float, heading_rad: float, in_box: bool) -> None:
        g = cfg.guppy
        dt = cfg.dt_s
        self.dt_s = dt
        self.traits = traits
        self._d = draws
        self._box = box
        self.body_length_cm = traits.body_length_cm
        # kinematics
        self._decay = math.exp(-dt / g.coast_decay_s)
        self._tau_min = g.kick_tau_min_s
        self._tau_mean = g.kick_tau_mean_s
        self._v_kick = traits.kick_speed_cm_s
        self._v_kick_sd = g.kick_speed_kick_log_sd
        self._rest_p = traits.rest_probability
        self._rest_mean = g.rest_mean_s
        self._v_rest = g.rest_kick_speed_cm_s
        self._v_rest_sd = g.rest_kick_log_sd
        self._turn_steps = max(1, int(round(g.turn_spread_s / dt)))
        self._jitter = g.heading_jitter_rad
        self._wob_a = math.exp(-dt / g.wobble_time_s)
        self._wob_rest = g.wobble_rest_rad * math.sqrt(1.0 - self._wob_a * self._wob_a)
        self._wob_speed = g.wobble_per_cm_s_rad * math.sqrt(1.0 - self._wob_a * self._wob_a)
        self._wob_vmax = g.wobble_speed_max_cm_s
        self._thig_g, self._thig_r = g.thigmotaxis_gamma, g.thigmotaxis_distance_cm
        # walls
        self._hw = tank.half_width_cm
        self._hh = tank.half_height_cm
        self._lim_x = tank.half_width_cm - g.wall_clearance_cm
        self._lim_y = tank.half_height_cm - g.wall_clearance_cm
        self._gw, self._lw, self._ew = g.wall_gamma, g.wall_length_cm, g.wall_epsilon
        self._gr, self._alpha = g.noise_gamma, g.noise_wall_alpha
        self._deflect = g.wall_deflection_rad
        # social
        self._ga, self._la, self._d0 = g.attraction_gamma, g.attraction_length_cm, g.attraction_d0_cm
        self._gal, self._lal = g.alignment_gamma, g.alignment_length_cm
        self._speed_match = g.speed_matching_gain
        self._wake_cm = g.wake_distance_cm
        self._rest_contagion = g.rest_contagion
        self._rest_refractory = g.rest_refractory_s
        self.school: list[SimulatedGuppy] = [self]
        # body-body contacts: hard core (a capsule along the body axis) and soft repulsion
        self.core_radius_cm = 0.5 * g.contact_distance_cm * traits.body_length_cm / g.body_length_cm
        self.core_half_cm = max(0.0, 0.5 * traits.body_length_cm - self.core_radius_cm)
        self._rep_range = g.repulsion_range_cm
        self._rep_gamma = g.repulsion_gamma
        self._rep_brake = g.repulsion_brake
        # replica
        self._interest0 = traits.interest0
        self._hab = traits.habituation_s
        self._floor = g.interest_floor
        self._replica_range = g.replica_range_cm
        self._grep, self._garep = g.replica_attraction_gamma, g.replica_alignment_gamma
        self._follow_d = g.follow_distance_cm
        self._follow_gain = g.follow_gain_per_s
        self._follow_vmax = g.follow_speed_max_cm_s
        self._follow_start = g.follow_start_rate_per_s
        self._follow_stop = g.follow_stop_rate_per_s
        self._idle_gain = g.idle_attraction
        self._keep_away = g.keep_away_cm
        self._keep_gain = g.keep_away_gain
        self._keep_speed = g.keep_away_speed_cm_s
        # avoidance
        self._zone_r = traits.zone_radius_cm
        self._z0 = g.zone_factor_initial
        self._zmin, self._zmax = g.zone_factor_min, g.zone_factor_max
        self._intrusion = g.zone_intrusion_speed_cm_s
        self._grow, self._shrink = traits.zone_grow, g.zone_shrink
        self._tol = traits.tolerance_cm_s
        self._threat_range = g.threat_range_cm
        self._speed_scale = g.threat_speed_scale_cm_s
        self._dpow = g.directness_power
        self._esc_rate, self._zone_rate = g.escape_rate_per_s, g.zone_escape_rate_per_s
        self._v_esc = g.escape_speed_cm_s
        self._esc_sd = g.escape_heading_sd_rad
        self._esc_steps = max(1, int(round(g.escape_turn_s / dt)))
        self._refractory = g.escape_refractory_s
        self._flee_s = g.flee_duration_s
        self._flee_speed = g.flee_speed_cm_s
        self._w_gain = g.wariness_gain
        self._w_decay = math.exp(-dt / g.wariness_decay_s)
        self._w_sens = g.wariness_sensitisation
        # box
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
        self.x_cm = float(x_cm)
        self.y_cm = float(y_cm)
        self.heading_rad = wrap(float(heading_rad))
        self.wobble_rad = 0.0
        self.body_heading_rad = self.heading_rad
        self.speed_cm_s = 0.0
        self.t_s = 0.0
        self.in_box = bool(in_box)
        self.free_since_s = None if in_box else 0.0
        self.zone_factor = self._z0
        self.wariness = 0.0
        self.escapes = 0
        self.following = False
        self.follow_bouts = 0
        self.resting = False
        self._rest_until = 0.0
        self._active_until = 0.0
        self._turn_left = 0
        self._turn_per_step = 0.0
        self._kick_left = self._d.uniform() * self._tau_mean
        self._refr_left = 0.0
        self._flee_until = -1.0
        self._exiting_until = -1.0
        self._last_kick_t = 0.0

    # -- derived -----------------------------------------------------------------------------------
    def interest_now(self) -> float:
        """interest0 * (floor + (1 - floor) * exp(-t_free / habituation)) * (1 - wariness); 0 inside the box."""
        if self.free_since_s is None:
            return 0.0
        fade = self._floor + (1.0 - self._floor) * math.exp(-(self.t_s - self.free_since_s) / self._hab)
        return self._interest0 * fade * (1.0 - self.wariness)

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

    @property
    def zone_radius_cm(self) -> float:
        return self._zone_r * self.zone_factor

    # -- one control step --------------------------------------------------------------------------
    def step(self, has_robot: bool, rx: float, ry: float, rvx: float, rvy: float, r_heading: float) -> None:
        dt = self.dt_s
        self.t_s += dt
        x, y, h = self.x_cm, self.y_cm, self.heading_rad
        box = self._box
        if has_robot and not (self.in_box and box.box_present):
            dx = x - rx
            dy = y - ry
            dist = math.sqrt(dx * dx + dy * dy) + 1e-9
            u = (rvx * dx + rvy * dy) / dist  # robot speed towards the fish
            z = self.zone_factor
            in_zone = dist < self._zone_r * z
            if in_zone and u > self._intrusion:
                # intruded upon: the robot is inside the zone and coming closer
                z *= self._grow
                if z > self._zmax:
                    z = self._zmax
            else:
                z *= self._shrink
                if z < self._zmin:
                    z = self._zmin
            self.zone_factor = z
            if self._refr_left > 0.0:
                self._refr_left -= dt
            elif dist < self._threat_range:
                if u > 0.0:
                    directness = u / (math.sqrt(rvx * rvx + rvy * rvy) + 1e-9)
                    hz = escape_hazard_per_s(self._esc_rate, self._zone_rate, 1.0 - dist / self._threat_range,
                                             u, self._tol, self._speed_scale, directness, self._dpow,
                                             z / self._z0, in_zone, self._w_sens, self.wariness)
                    if hz > 0.0 and self._d.uniform() < hz * dt:
                        self._escape(dx, dy)
        if self.wariness > 0.0:
            self.wariness *= self._w_decay

        self._kick_left -= dt
        if self._kick_left <= 0.0:
            self._kick(has_robot, rx, ry, rvx, rvy, r_heading)

        # heading: the kick's spread turn plus jitter
        h = self.heading_rad
        if self._turn_left > 0:
            h += self._turn_per_step
            self._turn_left -= 1
        if self._jitter > 0.0:
            h += self._jitter * self._d.normal()
        h = (h + _PI) % _TWO_PI - _PI
        v = self.speed_cm_s * self._decay
        self.speed_cm_s = v
        # body undulation: the body axis wobbles about the swimming direction, more at speed
        vw = v if v < self._wob_vmax else self._wob_vmax
        self.wobble_rad = self._wob_a * self.wobble_rad + (self._wob_rest + self._wob_speed * vw) * self._d.normal()
        nx = x + v * math.cos(h) * dt
        ny = y + v * math.sin(h) * dt
        # tank walls: stop at the wall and slide along it
        lx, ly = self._lim_x, self._lim_y
        # (the new heading runs along the wall, turned wall_deflection_rad away from it)
        if nx > lx or nx < -lx:
            away = -1.0 if nx > 0.0 else 1.0  # +x side: turn towards -x
            up = math.sin(h) >= 0.0
            nx = lx if nx > lx else -lx
            h = (0.5 * _PI if up else -0.5 * _PI) + (-away if up else away) * self._deflect
        if ny > ly or ny < -ly:
            away = -1.0 if ny > 0.0 else 1.0
            right = math.cos(h) >= 0.0
            ny = ly if ny > ly else -ly
            h = (0.0 if right else _PI) + (away if right else -away) * self._deflect
        if box.box_present:
            nx, ny, h = self._box_collide(x, y, nx, ny, h)
            nx, ny = self._box_clear(nx, ny)
        self.x_cm, self.y_cm, self.heading_rad = nx, ny, h
        self.body_heading_rad = (h + self.wobble_rad + _PI) % _TWO_PI - _PI

    def nudge(self, dx_cm: float, dy_cm: float) -> bool:
        """Move by (dx, dy) after a body contact, within the walls and not through the start box's wall
        (a push across it slides along it). False when a wall took most of the push."""
        nx, ny = self.x_cm + dx_cm, self.y_cm + dy_cm
        lx, ly = self._lim_x, self._lim_y
        nx = lx if nx > lx else (-lx if nx < -lx else nx)
        ny = ly if ny > ly else (-ly if ny < -ly else ny)
        if self._box.box_present:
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
                    return False
            nx, ny = self._box_clear(nx, ny)
        mx, my = nx - self.x_cm, ny - self.y_cm
        self.x_cm, self.y_cm = nx, ny
        return mx * mx + my * my > 0.25 * (dx_cm * dx_cm + dy_cm * dy_cm)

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

    # -- heavier work, at kicks ----------------------------------------------------------------------
    def _escape(self, dx: float, dy: float) -> None:
        """A fast start away from the robot (dx, dy = fish - robot)."""
        d = self._d
        away = math.atan2(dy, dx) + self._esc_sd * d.normal()
        turn = wrap(away - self.heading_rad) + self._wall_sum(self.x_cm, self.y_cm, away)[0]
        self._turn_left = self._esc_steps
        self._turn_per_step = turn / self._esc_steps
        self.speed_cm_s = self._v_esc * math.exp(0.2 * d.normal())
        self._kick_left = kick_duration_s(self._tau_min, self._tau_mean, d.uniform(), d.uniform())
        self._refr_left = self._refractory
        self._flee_until = self.t_s + self._flee_s
        self.wariness += self._w_gain * (1.0 - self.wariness)
        self.resting = False
        self.following = False
        self.escapes += 1

    def _wall_sum(self, x: float, y: float, h: float) -> tuple[float, float]:
        """(wall turn summed over the four walls and, if present, the box's hypotenuse; min wall distance)."""
        gw, lw, ew = self._gw, self._lw, self._ew
        reach = 3.0 * lw
        turn = 0.0
        rmin = 1e9
        # (distance, direction towards the wall) for x = +hw, x = -hw, y = +hh, y = -hh
        r = self._hw - x
        if r < rmin:
            rmin = r
        if r < reach:
            turn += wall_turn_rad(gw, lw, ew, r, wrap(h))
        r = self._hw + x
        if r < rmin:
            rmin = r
        if r < reach:
            turn += wall_turn_rad(gw, lw, ew, r, wrap(h - _PI))
        r = self._hh - y
        if r < rmin:
            rmin = r
        if r < reach:
            turn += wall_turn_rad(gw, lw, ew, r, wrap(h - 0.5 * _PI))
        r = self._hh + y
        if r < rmin:
            rmin = r
        if r < reach:
            turn += wall_turn_rad(gw, lw, ew, r, wrap(h + 0.5 * _PI))
        if self._thig_g > 0.0 and rmin > self._thig_r:
            # thigmotaxis: far from the walls, turn towards the nearest one
            if rmin == self._hw - x:
                wd = 0.0
            elif rmin == self._hw + x:
                wd = _PI
            elif rmin == self._hh - y:
                wd = 0.5 * _PI
            else:
                wd = -0.5 * _PI
            excess = (rmin - self._thig_r) / self._thig_r
            turn += self._thig_g * (excess if excess < 1.0 else 1.0) * math.sin(wd - h)
        box = self._box
        if box.box_present:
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
                turn += wall_turn_rad(gw, lw, ew, r, wrap(h - wdir))
                if r < rmin:
                    rmin = r
        return turn, rmin

    def _kick(self, has_robot: bool, rx: float, ry: float, rvx: float, rvy: float, r_heading: float) -> None:
        d = self._d
        t = self.t_s
        x, y, h = self.x_cm, self.y_cm, self.heading_rad
        self._kick_left = kick_duration_s(self._tau_min, self._tau_mean, d.uniform(), d.uniform())
        # pauses (contagious: a resting mate nearby makes a pause more likely)
        if self.resting:
            if t >= self._rest_until:
                self.resting = False
                self._active_until = t + self._rest_refractory
        elif t >= self._active_until:
            p_rest = self._rest_p
            if len(self.school) > 1:
                for o in self.school:
                    if o is not self and o.resting:
                        ox, oy = o.x_cm - x, o.y_cm - y
                        if ox * ox + oy * oy < self._wake_cm * self._wake_cm:
                            p_rest += self._rest_contagion
            if d.uniform() < p_rest:
                self.resting = True
                self._rest_until = t - self._rest_mean * math.log(d.uniform())
        wall, rmin = self._wall_sum(x, y, h)
        q = rmin / self._lw
        turn = wall + self._gr * (1.0 - self._alpha * math.exp(-q * q)) * d.normal()
        if self.resting:
            v0 = self._v_rest * math.exp(self._v_rest_sd * d.normal())
        else:
            v0 = self._v_kick * math.exp(self._v_kick_sd * d.normal())
        # other fish: attraction, alignment, speed matching (speed up behind, slow down ahead), waking
        brake = 1.0
        if len(self.school) > 1:
            boost = 0.0
            for o in self.school:
                if o is self:
                    continue
                ox, oy = o.x_cm - x, o.y_cm - y
                dd = math.sqrt(ox * ox + oy * oy) + 1e-9
                psi = math.atan2(oy, ox) - h
                turn += attraction_turn_rad(self._ga, self._d0, self._la, dd, psi)
                turn += alignment_turn_rad(self._gal, self._lal, dd, o.heading_rad - h)
                if dd < self._rep_range:
                    turn += repulsion_turn_rad(self._rep_gamma, self._rep_range, dd, psi)
                    c = math.cos(psi)
                    if c > 0.0:  # a body ahead: do not swim into it
                        brake *= 1.0 - self._rep_brake * (1.0 - dd / self._rep_range) * c
                q = (dd - self._d0) / self._la
                boost += math.cos(psi) * (q if q < 1.0 else 1.0)
                if self.resting and dd > self._wake_cm and not o.resting:
                    self.resting = False
                    self._active_until = t + self._rest_refractory
                    v0 = self._v_kick * math.exp(self._v_kick_sd * d.normal())
            v0 *= max(0.2, 1.0 + self._speed_match * boost) * (brake if brake > 0.0 else 0.0)
        box = self._box
        inside = self.in_box and box.box_present
        # fleeing: for a while after an escape the fish keeps swimming fast away from the robot
        if has_robot and t < self._flee_until:
            away = math.atan2(y - ry, x - rx)
            turn = 0.5 * turn + 0.5 * wrap(away - h)
            vf = self._flee_speed * math.exp(self._v_kick_sd * d.normal())
            if vf > v0:
                v0 = vf
        # the replica: following bouts start (rate x interest) and end (rate x (1 - interest)); while
        # following, the full attraction and alignment and a catch-up kick speed; otherwise a weak pull
        if has_robot and not inside:
            interest = self.interest_now()
            ox, oy = rx - x, ry - y
            dd = math.sqrt(ox * ox + oy * oy) + 1e-9
            elapsed = t - self._last_kick_t
            if self.following:
                if dd > self._replica_range or d.uniform() < self._follow_stop * (1.0 - interest) * elapsed:
                    self.following = False
            elif dd < self._replica_range and d.uniform() < self._follow_start * interest * elapsed:
                self.following = True
                self.follow_bouts += 1
            if dd < self._rep_range:
                turn += repulsion_turn_rad(self._rep_gamma, self._rep_range, dd, math.atan2(oy, ox) - h)
            if dd < self._replica_range:
                zone = self._zone_r * self.zone_factor
                psi = math.atan2(oy, ox) - h
                rv2 = rvx * rvx + rvy * rvy
                if self.following:
                    gain = 1.0
                    d0 = self._follow_d if self._follow_d > zone else zone
                else:
                    # outside a bout the fish keeps its distance, the more the less interested it is
                    d0 = self._follow_d + self._keep_away * (1.0 - interest)
                    if zone > d0:
                        d0 = zone
                    if dd < d0:
                        gain = self._keep_gain * (1.0 - interest)
                        keep = self._keep_speed * (1.0 - interest)
                        if keep > v0:
                            v0 = keep
                            self.resting = False
                    else:
                        gain = self._idle_gain * interest
                turn += gain * attraction_turn_rad(self._grep, d0, self._replica_range, dd, psi)
                if rv2 > 1.0:
                    turn += gain * alignment_turn_rad(self._garep, self._replica_range, dd, r_heading - h)
                if self.following and dd > d0 and math.cos(psi) > 0.0:
                    catch = self._follow_gain * (dd - d0) + math.sqrt(rv2)
                    if catch > self._follow_vmax:
                        catch = self._follow_vmax
                    if catch > v0:
                        v0 = catch
                        self.resting = False
        # leaving the start box
        if inside and box.door_open:
            if t < self._exiting_until:
                bearing = math.atan2(self._exit_y - y, self._exit_x - x)
                turn = (1.0 - self._door_steer) * turn + self._door_steer * wrap(bearing - h)
                if v0 < self._v_kick:
                    v0 = self._v_kick
                self.resting = False
            elif d.uniform() < self.exit_hazard_per_s(has_robot, rx, ry) * (t - self._last_kick_t):
                    self._exiting_until = t + self._patience
        self._last_kick_t = t
        if turn > _PI:
            turn = _PI
        elif turn < -_PI:
            turn = -_PI
        n = self._turn_steps
        self._turn_left = n
        self._turn_per_step = turn / n
        self.speed_cm_s = v0
