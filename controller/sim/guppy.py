"""The simulated guppy (docs/method.md §11): burst-and-coast swimming, walls, start box, replica, avoidance, groups.

Every control step (cheap, plain floats): the fish senses the robot (personal zone, escape hazard:
controller.sim.avoidance), and between kicks it coasts: the speed decays (exp(-dt / coast_decay_s)), the
heading turns by the current kick's spread turn, the body axis wobbles about it (the reported heading), the
fish moves, and the tank walls and the start box (controller.sim.start_box) stop it. At a kick (every tau s,
Calovi et al. 2018) the heavier work is done, in named steps:

1. a pause starts or ends (contagious in a group);
2. the heading change = wall avoidance + noise + thigmotaxis, the kick speed drawn;
3. the school: attraction, alignment, soft repulsion, speed matching, waking;
4. fleeing after an escape (controller.sim.avoidance);
5. the replica: following bouts, attraction or keeping away, catching up (controller.sim.replica_following);
6. leaving the start box through its door (controller.sim.start_box).

The formulas are small pure functions in controller.sim.guppy_formulas; the hard core between bodies is
controller.sim.hard_core. The full description with every parameter's source: docs/guppy-model.md.
"""

from __future__ import annotations

import math

from controller.config import TanksideConfig
from controller.geometry import Tank
from controller.sim.avoidance import Avoidance
from controller.rules import rule
from controller.sim.draws import Draws, next_uniform
from controller.sim.guppy_formulas import (
    alignment_turn_rad,
    attraction_turn_rad,
    kick_duration_s,
    repulsion_turn_rad,
    slide_along_tank_wall,
    tank_wall_sum,
    wrap,
)
from controller.sim.guppy_records import GuppyParams, GuppyState
from controller.sim.population import GuppyTraits
from controller.sim.replica_following import ReplicaFollowing
from controller.sim.start_box import StartBox, StartBoxSides

_PI = math.pi
_TWO_PI = 2.0 * math.pi


class SimulatedGuppy(Avoidance, ReplicaFollowing, StartBoxSides):
    """One simulated fish. The world calls :meth:`step` once per control step."""

    def __init__(self, cfg: TanksideConfig, traits: GuppyTraits, draws: Draws, tank: Tank, box: StartBox,
                 x_cm: float, y_cm: float, heading_rad: float, in_box: bool) -> None:
        g = cfg.guppy
        dt = cfg.dt_s
        self.dt_s = dt
        self.traits = traits
        self._d = draws
        self._box = box
        self.body_length_cm = traits.body_length_cm
        self._init_burst_and_coast(g, traits, dt)
        self._init_walls(g, tank)
        self._init_school(g, traits)
        self._init_replica_following(g, traits)
        self._init_avoidance(g, traits, dt)
        self._init_start_box(g, traits, tank, in_box)
        # pose and timing
        self.x_cm = float(x_cm)
        self.y_cm = float(y_cm)
        self.heading_rad = wrap(float(heading_rad))
        self.wobble_rad = 0.0
        self.body_heading_rad = self.heading_rad
        self.speed_cm_s = 0.0
        self.t_s = 0.0
        self.resting = False
        self.frozen = False  # the current pause is a freeze (see _pause_or_resume)
        self._rest_until = 0.0
        self._active_until = 0.0
        self._turn_left = 0
        self._turn_per_step = 0.0
        self._kick_left = self._d.uniform() * self._tau_mean
        self._last_kick_t = 0.0

    def _init_burst_and_coast(self, g, traits: GuppyTraits, dt: float) -> None:
        self._decay = math.exp(-dt / g.coast_decay_s)
        self._tau_min = g.kick_tau_min_s
        self._tau_mean = g.kick_tau_mean_s
        self._v_kick = traits.kick_speed_cm_s
        self._v_kick_sd = g.kick_speed_kick_log_sd
        self._rest_p = traits.rest_probability
        self._rest_mean = g.rest_mean_s
        self._idle_pause = g.idle_pause_factor
        self._idle_rest_mean = g.rest_mean_s * g.idle_pause_length_factor  # an idle pause's (and a freeze's) mean, s
        self._freeze = g.freeze_chance_per_kick
        self._v_rest = g.rest_kick_speed_cm_s
        self._v_rest_sd = g.rest_kick_log_sd
        self._turn_steps = max(1, int(round(g.turn_spread_s / dt)))
        self._jitter = g.heading_jitter_rad
        self._wob_a = math.exp(-dt / g.wobble_time_s)
        self._wob_rest = g.wobble_rest_rad * math.sqrt(1.0 - self._wob_a * self._wob_a)
        self._wob_speed = g.wobble_per_cm_s_rad * math.sqrt(1.0 - self._wob_a * self._wob_a)
        self._wob_vmax = g.wobble_speed_max_cm_s

    def _init_walls(self, g, tank: Tank) -> None:
        self._hw = tank.half_width_cm
        self._hh = tank.half_height_cm
        self._lim_x = tank.half_width_cm - g.wall_clearance_cm
        self._lim_y = tank.half_height_cm - g.wall_clearance_cm
        self._gw, self._lw, self._ew = g.wall_gamma, g.wall_length_cm, g.wall_epsilon
        self._gr, self._alpha = g.noise_gamma, g.noise_wall_alpha
        self._deflect = g.wall_deflection_rad
        self._thig_g, self._thig_r = g.thigmotaxis_gamma, g.thigmotaxis_distance_cm

    def _init_school(self, g, traits: GuppyTraits) -> None:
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

    # -- the typed records (controller.sim.guppy_records) ----------------------------------------------
    def params(self) -> GuppyParams:
        """This fish's parameters as one typed record (what the compiled engine takes)."""
        return GuppyParams(
            decay=self._decay, tau_min=self._tau_min, tau_mean=self._tau_mean, v_kick=self._v_kick,
            v_kick_sd=self._v_kick_sd, rest_p=self._rest_p, rest_mean=self._rest_mean, v_rest=self._v_rest,
            v_rest_sd=self._v_rest_sd, turn_steps=self._turn_steps, jitter=self._jitter, wob_a=self._wob_a,
            wob_rest=self._wob_rest, wob_speed=self._wob_speed, wob_vmax=self._wob_vmax, hw=self._hw,
            hh=self._hh, lim_x=self._lim_x, lim_y=self._lim_y, gw=self._gw, lw=self._lw, ew=self._ew,
            gr=self._gr, alpha=self._alpha, deflect=self._deflect, thig_g=self._thig_g, thig_r=self._thig_r,
            rest_refractory=self._rest_refractory, core_radius_cm=self.core_radius_cm,
            core_half_cm=self.core_half_cm, rep_range=self._rep_range, rep_gamma=self._rep_gamma,
            interest0=self._interest0, hab=self._hab, floor=self._floor, replica_range=self._replica_range,
            grep=self._grep, garep=self._garep, follow_d=self._follow_d, follow_gain=self._follow_gain,
            follow_vmax=self._follow_vmax, follow_match=self._follow_match, follow_start=self._follow_start,
            follow_stop=self._follow_stop, idle_gain=self._idle_gain, keep_away=self._keep_away,
            keep_gain=self._keep_gain, keep_speed=self._keep_speed, w_slowing=self._w_slowing,
            follow_power=self._follow_power, join_gain=self._join_gain, join_range=self._join_range,
            follow_pause=self._follow_pause, idle_pause=self._idle_pause,
            idle_rest_mean=self._idle_rest_mean, freeze=self._freeze, u_power=self._u_power,
            u_gain=self._u_gain, u_range=self._u_range, u_decay=self._u_decay, zone_r=self._zone_r,
            z0=self._z0, zmin=self._zmin, zmax=self._zmax, intrusion=self._intrusion, grow=self._grow,
            shrink=self._shrink, tol=self._tol, threat_range=self._threat_range,
            speed_scale=self._speed_scale, dpow=self._dpow, esc_rate=self._esc_rate,
            zone_rate=self._zone_rate, zone_speed=self._zone_speed, v_esc=self._v_esc, esc_sd=self._esc_sd,
            esc_steps=self._esc_steps, refractory=self._refractory, flee_s=self._flee_s,
            flee_speed=self._flee_speed, w_gain=self._w_gain, w_decay=self._w_decay, w_sens=self._w_sens,
            bcx=self._bcx, bcy=self._bcy, bsx=self._bsx, bsy=self._bsy, leg=self._leg,
            door_half=self._door_half, door_x=self._door_x, door_y=self._door_y,
            door_open_half=self._door_open_half, box_clear_cm=self._box_clear_cm, exit_x=self._exit_x,
            exit_y=self._exit_y, emerge_rate=self._emerge_rate, emerge_pull=self._emerge_pull,
            emerge_range=self._emerge_range, lid_urge=self._lid_urge, patience=self._patience,
            door_steer=self._door_steer, dt_s=self.dt_s)

    def state(self) -> GuppyState:
        """This fish's state as one typed record (flags 0/1, free_since_s -1 in the box)."""
        return GuppyState(
            x_cm=float(self.x_cm), y_cm=float(self.y_cm), heading_rad=float(self.heading_rad),
            wobble_rad=float(self.wobble_rad), body_heading_rad=float(self.body_heading_rad),
            speed_cm_s=float(self.speed_cm_s), t_s=float(self.t_s), resting=1.0 if self.resting else 0.0,
            rest_until=float(self._rest_until), active_until=float(self._active_until),
            turn_left=float(self._turn_left), turn_per_step=float(self._turn_per_step),
            kick_left=float(self._kick_left), last_kick_t=float(self._last_kick_t),
            zone_factor=float(self.zone_factor), wariness=float(self.wariness),
            refr_left=float(self._refr_left), flee_until=float(self._flee_until), following=1.0 if
            self.following else 0.0, in_box=1.0 if self.in_box else 0.0, free_since_s=-1.0 if
            self.free_since_s is None else self.free_since_s, exiting_until=float(self._exiting_until),
            frozen=1.0 if self.frozen else 0.0, unease=float(self.unease))

    # -- one control step --------------------------------------------------------------------------
    def step(self, has_robot: bool, rx: float, ry: float, rvx: float, rvy: float, r_heading: float) -> None:
        self.t_s += self.dt_s
        if has_robot and not (self.in_box and self._box.box_present):
            self._sense_the_robot(rx, ry, rvx, rvy)
        if self.wariness > 0.0:
            self.wariness *= self._w_decay
        if self.unease > 0.0 and self.free_since_s is not None:
            self.unease *= self._u_decay
        self._kick_left -= self.dt_s
        if self._kick_left <= 0.0:
            self._kick(has_robot, rx, ry, rvx, rvy, r_heading)
        self._coast()

    def _coast(self) -> None:
        """Between kicks: the spread turn, the coasting speed, the body's wobble, the move; the tank walls
        and the start box stop the fish."""
        dt = self.dt_s
        x, y = self.x_cm, self.y_cm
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
        lx, ly = self._lim_x, self._lim_y
        if nx > lx or nx < -lx or ny > ly or ny < -ly:
            nx, ny, h = self._slide_along_tank_wall(nx, ny, h)
        if self._box.box_present:
            nx, ny, h = self._box_collide(x, y, nx, ny, h)
            nx, ny = self._box_clear(nx, ny)
        self.x_cm, self.y_cm, self.heading_rad = nx, ny, h
        self.body_heading_rad = (h + self.wobble_rad + _PI) % _TWO_PI - _PI

    def _slide_along_tank_wall(self, nx: float, ny: float, h: float) -> tuple[float, float, float]:
        """Stop at the tank wall and slide along it (guppy_formulas.slide_along_tank_wall)."""
        return slide_along_tank_wall(self._lim_x, self._lim_y, self._deflect, nx, ny, h)

    def nudge(self, dx_cm: float, dy_cm: float) -> bool:
        """Move by (dx, dy) after a body contact (controller.sim.hard_core), within the walls and not through
        the start box's wall (a push across it slides along it). False when a wall took most of the push."""
        nx, ny = self.x_cm + dx_cm, self.y_cm + dy_cm
        lx, ly = self._lim_x, self._lim_y
        nx = lx if nx > lx else (-lx if nx < -lx else nx)
        ny = ly if ny > ly else (-ly if ny < -ly else ny)
        if self._box.box_present:
            kept = self._keep_to_own_side(nx, ny)
            if kept is None:
                return False
            nx, ny = kept
        mx, my = nx - self.x_cm, ny - self.y_cm
        self.x_cm, self.y_cm = nx, ny
        return mx * mx + my * my > 0.25 * (dx_cm * dx_cm + dy_cm * dy_cm)

    # -- wall avoidance ----------------------------------------------------------------------------
    def _wall_sum(self, x: float, y: float, h: float) -> tuple[float, float]:
        """(wall turn summed over the four walls and, if present, the box's hypotenuse, plus thigmotaxis;
        min wall distance)."""
        turn, rmin = tank_wall_sum(self._hw, self._hh, self._gw, self._lw, self._ew, self._thig_g, self._thig_r,
                                   x, y, h)
        if self._box.box_present:
            turn, rmin = self._box_wall_term(x, y, h, 3.0 * self._lw, turn, rmin)
        return turn, rmin

    # -- the kick ----------------------------------------------------------------------------------
    def _kick(self, has_robot: bool, rx: float, ry: float, rvx: float, rvy: float, r_heading: float) -> None:
        """A new burst: the next kick's time, the heading change (spread over ``turn_spread_s``) and the
        kick speed, from the named steps of the module docstring."""
        d = self._d
        t = self.t_s
        self._kick_left = kick_duration_s(self._tau_min, self._tau_mean, d.uniform(), d.uniform())
        self._pause_or_resume(t, has_robot and self.free_since_s is not None and not self.following)
        turn, v0 = self._wall_noise_and_speed()
        if len(self.school) > 1:
            turn, v0 = self._school_terms(turn, v0, t)
        inside = self.in_box and self._box.box_present
        if has_robot and t < self._flee_until:
            turn, v0 = self._flee(turn, v0, rx, ry)
        if has_robot and not inside:
            turn, v0 = self._respond_to_replica(turn, v0, rx, ry, rvx, rvy, r_heading, t)
        if inside and self._box.door_open:
            turn, v0 = self._leave_the_box(turn, v0, has_robot, rx, ry, t)
        self._last_kick_t = t
        if turn > _PI:
            turn = _PI
        elif turn < -_PI:
            turn = -_PI
        n = self._turn_steps
        self._turn_left = n
        self._turn_per_step = turn / n
        self.speed_cm_s = v0

    def _pause_or_resume(self, t: float, idle: bool = False) -> None:
        """Pauses (the rule :func:`pause_or_resume`), the chance raised by each resting mate within
        ``wake_distance_cm`` (contagion). ``idle``: out of the box with the replica in the tank, not
        following it."""
        p_rest = self._rest_p
        if len(self.school) > 1 and not self.resting:
            x, y = self.x_cm, self.y_cm
            for o in self.school:
                if o is not self and o.resting:
                    ox, oy = o.x_cm - x, o.y_cm - y
                    if ox * ox + oy * oy < self._wake_cm * self._wake_cm:
                        p_rest += self._rest_contagion
        d = self._d
        self.resting, self.frozen, self._rest_until, self._active_until = pause_or_resume(
            t, idle, self.resting, self.frozen, self._rest_until, self._active_until, p_rest, self._rest_refractory,
            self._freeze, self._idle_rest_mean, self._rest_mean, self._idle_pause, d.rng, d.uniforms, d.idx)

    def _wall_noise_and_speed(self) -> tuple[float, float]:
        """The heading change from wall avoidance and noise (less noise near a wall), and the kick speed
        (log-normal about the fish's median; small while resting)."""
        d = self._d
        wall, rmin = self._wall_sum(self.x_cm, self.y_cm, self.heading_rad)
        q = rmin / self._lw
        turn = wall + self._gr * (1.0 - self._alpha * math.exp(-q * q)) * d.normal()
        if self.resting:
            v0 = self._v_rest * math.exp(self._v_rest_sd * d.normal())
        else:
            v0 = self._v_kick * math.exp(self._v_kick_sd * d.normal())
        return turn, v0

    def _school_terms(self, turn: float, v0: float, t: float) -> tuple[float, float]:
        """Other fish: attraction, alignment and soft repulsion turn the fish, speed matching (speed up
        behind a mate, slow down ahead) and the brake before a body ahead scale the kick speed, and an
        active mate swimming off wakes a resting fish."""
        d = self._d
        x, y, h = self.x_cm, self.y_cm, self.heading_rad
        brake = 1.0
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
        return turn, v0


@rule
def pause_or_resume(t: float, idle: bool, resting: bool, frozen: bool, rest_until: float, active_until: float,
                    p_rest: float, rest_refractory_s: float, freeze_chance: float, idle_rest_mean_s: float,
                    rest_mean_s: float, idle_pause: float, rng, ubuf, idx) -> tuple[bool, bool, float, float]:
    """docs/method.md §11 pauses, at a kick: a resting fish resumes when its pause is over (then stays active
    for ``rest_refractory_s``; after a freeze at once); an ``idle`` fish (out of the box with the replica
    in the tank, not following it) may freeze; an active one pauses with chance ``p_rest`` (x idle_pause
    when idle) for an exponential time of mean ``rest_mean_s`` (idle: ``idle_rest_mean_s``).
    Returns (resting, frozen, rest until, active until); the uniforms from the block ``ubuf``."""
    if resting:
        if t >= rest_until:
            resting = False
            active_until = t if frozen else t + rest_refractory_s
    elif idle and freeze_chance > 0.0 and next_uniform(rng, ubuf, idx) < freeze_chance:
        resting = True
        frozen = True
        rest_until = t - idle_rest_mean_s * math.log(next_uniform(rng, ubuf, idx))
    elif t >= active_until:
        mean_s = idle_rest_mean_s if idle else rest_mean_s
        if idle:
            p_rest *= idle_pause
        if next_uniform(rng, ubuf, idx) < p_rest:
            resting = True
            frozen = False
            rest_until = t - mean_s * math.log(next_uniform(rng, ubuf, idx))
    return resting, frozen, rest_until, active_until
