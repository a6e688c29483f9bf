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


def guppy_params(cfg: TanksideConfig, traits: GuppyTraits, tank: Tank) -> GuppyParams:
    """One fish's parameters (docs/method.md §11, docs/guppy-model.md) from the configuration, its traits and
    the tank: the typed record both engines take. Per-step factors for ``cfg.dt_s``."""
    g = cfg.guppy
    dt = cfg.dt_s
    wob_a = math.exp(-dt / g.wobble_time_s)
    core_radius_cm = 0.5 * g.contact_distance_cm * traits.body_length_cm / g.body_length_cm
    bcx, bcy = tank.box_corner
    door_x, door_y = tank.door
    nx, ny = tank.door_normal
    out = traits.body_length_cm  # a leaving fish aims one body length beyond the door (docs/method.md §2)
    return GuppyParams(
        # burst and coast
        decay=math.exp(-dt / g.coast_decay_s), tau_min=g.kick_tau_min_s, tau_mean=g.kick_tau_mean_s,
        v_kick=traits.kick_speed_cm_s, v_kick_sd=g.kick_speed_kick_log_sd, rest_p=traits.rest_probability,
        rest_mean=g.rest_mean_s, v_rest=g.rest_kick_speed_cm_s, v_rest_sd=g.rest_kick_log_sd,
        turn_steps=max(1, int(round(g.turn_spread_s / dt))), jitter=g.heading_jitter_rad, wob_a=wob_a,
        wob_rest=g.wobble_rest_rad * math.sqrt(1.0 - wob_a * wob_a),
        wob_speed=g.wobble_per_cm_s_rad * math.sqrt(1.0 - wob_a * wob_a), wob_vmax=g.wobble_speed_max_cm_s,
        # walls
        hw=tank.half_width_cm, hh=tank.half_height_cm, lim_x=tank.half_width_cm - g.wall_clearance_cm,
        lim_y=tank.half_height_cm - g.wall_clearance_cm, gw=g.wall_gamma, lw=g.wall_length_cm,
        ew=g.wall_epsilon, gr=g.noise_gamma, alpha=g.noise_wall_alpha, deflect=g.wall_deflection_rad,
        thig_g=g.thigmotaxis_gamma, thig_r=g.thigmotaxis_distance_cm,
        # the school and body contacts (a capsule along the body axis)
        rest_refractory=g.rest_refractory_s, core_radius_cm=core_radius_cm,
        core_half_cm=max(0.0, 0.5 * traits.body_length_cm - core_radius_cm), rep_range=g.repulsion_range_cm,
        rep_gamma=g.repulsion_gamma,
        # the replica (controller.sim.replica_following)
        interest0=traits.interest0, hab=traits.habituation_s, floor=g.interest_floor,
        replica_range=g.replica_range_cm, grep=g.replica_attraction_gamma, garep=g.replica_alignment_gamma,
        follow_d=g.follow_distance_cm, follow_gain=g.follow_gain_per_s, follow_vmax=g.follow_speed_max_cm_s,
        follow_match=g.follow_speed_match, follow_pace=g.follow_coast_pace, follow_esc=g.follow_escape_factor, follow_start=g.follow_start_rate_per_s,
        follow_stop=g.follow_stop_rate_per_s, idle_gain=g.idle_attraction, keep_away=g.keep_away_cm,
        keep_gain=g.keep_away_gain, keep_speed=g.keep_away_speed_cm_s, w_slowing=g.wariness_slowing,
        follow_power=g.follow_interest_power, join_gain=g.follow_join_gain, join_range=g.follow_join_range_cm,
        follow_pause=g.follow_pause_after_escape_s, welcome_speed=g.welcome_speed_cm_s, welcome_gain=g.welcome_gain,
        welcome_kick=g.welcome_kick_speed_cm_s, welcome_power=g.welcome_unease_power,
        welcome_crossing=g.welcome_crossing_power,
        # pauses
        idle_pause=g.idle_pause_factor, idle_rest_mean=g.rest_mean_s * g.idle_pause_length_factor,
        freeze=g.freeze_chance_per_kick,
        # avoidance (controller.sim.avoidance)
        u_power=g.unease_power, u_gain=g.unease_gain_per_s, u_range=g.unease_range_cm,
        u_decay=math.exp(-dt / g.unease_decay_s), zone_r=traits.zone_radius_cm, z0=g.zone_factor_initial,
        zmin=g.zone_factor_min, zmax=g.zone_factor_max, intrusion=g.zone_intrusion_speed_cm_s,
        grow=traits.zone_grow, shrink=g.zone_shrink, tol=traits.tolerance_cm_s, threat_range=g.threat_range_cm,
        speed_scale=g.threat_speed_scale_cm_s, dpow=g.directness_power, esc_rate=g.escape_rate_per_s,
        zone_rate=g.zone_escape_rate_per_s, zone_speed=g.zone_escape_speed_cm_s, v_esc=g.escape_speed_cm_s,
        esc_sd=g.escape_heading_sd_rad, esc_steps=max(1, int(round(g.escape_turn_s / dt))),
        refractory=g.escape_refractory_s, flee_s=g.flee_duration_s, flee_speed=g.flee_speed_cm_s,
        w_gain=g.wariness_gain, w_decay=math.exp(-dt / g.wariness_decay_s), w_sens=g.wariness_sensitisation,
        # the start box (controller.sim.start_box); the fish's centre passes the door posts by half its width
        bcx=bcx, bcy=bcy, bsx=tank.sx, bsy=tank.sy, leg=tank.box_leg_cm,
        door_half=0.5 * tank.door_width_cm - 0.5 * g.body_width_ratio * traits.body_length_cm,
        door_x=door_x, door_y=door_y, door_open_half=0.5 * tank.door_width_cm, box_clear_cm=g.wall_clearance_cm,
        exit_x=door_x + out * nx, exit_y=door_y + out * ny,
        emerge_rate=g.emergence_rate_per_s * traits.emergence_drive, emerge_pull=g.emergence_replica_pull,
        emerge_range=g.emergence_replica_range_cm, lid_urge=g.lid_urge_factor, patience=g.exit_patience_s,
        door_steer=g.door_steer, dt_s=dt)


class TankWalls:
    """The walls a guppy turns from: the tank's four (and thigmotaxis) and, while present, the start box's
    hypotenuse. A collaborator of SimulatedGuppy, given explicit references: the typed parameters ``p``, the
    box (StartBox) and the fish's start-box sides (the hypotenuse's term)."""

    __slots__ = ("p", "box", "box_sides")

    def __init__(self, p: GuppyParams, box: StartBox, box_sides: StartBoxSides) -> None:
        self.p = p
        self.box = box
        self.box_sides = box_sides

    def wall_sum(self, x: float, y: float, h: float) -> tuple[float, float]:
        """(wall turn summed over the four walls and, if present, the box's hypotenuse, plus thigmotaxis;
        min wall distance)."""
        p = self.p
        turn, rmin = tank_wall_sum(p.hw, p.hh, p.gw, p.lw, p.ew, p.thig_g, p.thig_r, x, y, h)
        if self.box.box_present:
            turn, rmin = self.box_sides.box_wall_term(x, y, h, 3.0 * p.lw, turn, rmin)
        return turn, rmin


class SimulatedGuppy:
    """One simulated fish. The world calls :meth:`step` once per control step.

    The fish holds its state (pose, timing, pauses, the avoidance's, the bouts', the box's; the fields of
    GuppyState plus the counters ``escapes`` and ``follow_bouts``) and its typed parameters ``p``
    (GuppyParams); the parts of its behaviour are collaborators given those explicitly: ``walls``
    (TankWalls), ``avoidance`` (controller.sim.avoidance.Avoidance), ``replica``
    (controller.sim.replica_following.ReplicaFollowing) and ``box_sides``
    (controller.sim.start_box.StartBoxSides)."""

    def __init__(self, cfg: TanksideConfig, traits: GuppyTraits, draws: Draws, tank: Tank, box: StartBox,
                 x_cm: float, y_cm: float, heading_rad: float, in_box: bool) -> None:
        g = cfg.guppy
        p = guppy_params(cfg, traits, tank)
        self.p = p
        self.dt_s = p.dt_s
        self.traits = traits
        self.draws = draws
        self.box = box
        self.body_length_cm = traits.body_length_cm
        self.core_radius_cm = p.core_radius_cm
        self.core_half_cm = p.core_half_cm
        # the school (the world sets it) and its parameters not in GuppyParams (one fish alone has no mates)
        self.school: list[SimulatedGuppy] = [self]
        self._ga, self._la, self._d0 = g.attraction_gamma, g.attraction_length_cm, g.attraction_d0_cm
        self._gal, self._lal = g.alignment_gamma, g.alignment_length_cm
        self._speed_match = g.speed_matching_gain
        self._wake_cm = g.wake_distance_cm
        self._rest_contagion = g.rest_contagion
        self._rep_brake = g.repulsion_brake
        # collaborators
        self.box_sides = StartBoxSides(p, box, self, draws)
        self.walls = TankWalls(p, box, self.box_sides)
        self.avoidance = Avoidance(p, self, draws, self.walls)
        self.replica = ReplicaFollowing(p, self, draws)
        # state: avoidance
        self.zone_factor = p.z0
        self.wariness = 0.0
        self.unease = g.unease_initial * (1.0 - traits.boldness)
        self.escapes = 0
        self.refr_left = 0.0
        self.flee_until = -1.0
        # state: following bouts
        self.following = False
        self.follow_bouts = 0
        # state: the start box
        self.in_box = bool(in_box)
        self.free_since_s = None if in_box else 0.0
        self.exiting_until = -1.0
        # state: pose and timing
        self.x_cm = float(x_cm)
        self.y_cm = float(y_cm)
        self.heading_rad = wrap(float(heading_rad))
        self.wobble_rad = 0.0
        self.body_heading_rad = self.heading_rad
        self.speed_cm_s = 0.0
        self.t_s = 0.0
        self.resting = False
        self.frozen = False  # the current pause is a freeze (see _pause_or_resume)
        self.rest_until = 0.0
        self.active_until = 0.0
        self.turn_left = 0
        self.turn_per_step = 0.0
        self.kick_left = draws.uniform() * p.tau_mean
        self.last_kick_t = 0.0

    def set_params(self, p: GuppyParams) -> None:
        """Give this fish (and its collaborators) other parameters, e.g. ``fish.p._replace(rest_p=0.0)``."""
        self.p = p
        self.dt_s = p.dt_s
        self.core_radius_cm = p.core_radius_cm
        self.core_half_cm = p.core_half_cm
        for part in (self.box_sides, self.walls, self.avoidance, self.replica):
            part.p = p

    # -- the typed records (controller.sim.guppy_records) ----------------------------------------------
    def params(self) -> GuppyParams:
        """This fish's parameters as one typed record (what the compiled engine takes)."""
        return self.p

    def state(self) -> GuppyState:
        """This fish's state as one typed record (flags 0/1, free_since_s -1 in the box)."""
        return GuppyState(
            x_cm=float(self.x_cm), y_cm=float(self.y_cm), heading_rad=float(self.heading_rad),
            wobble_rad=float(self.wobble_rad), body_heading_rad=float(self.body_heading_rad),
            speed_cm_s=float(self.speed_cm_s), t_s=float(self.t_s), resting=1.0 if self.resting else 0.0,
            rest_until=float(self.rest_until), active_until=float(self.active_until),
            turn_left=float(self.turn_left), turn_per_step=float(self.turn_per_step),
            kick_left=float(self.kick_left), last_kick_t=float(self.last_kick_t),
            zone_factor=float(self.zone_factor), wariness=float(self.wariness),
            refr_left=float(self.refr_left), flee_until=float(self.flee_until), following=1.0 if
            self.following else 0.0, in_box=1.0 if self.in_box else 0.0, free_since_s=-1.0 if
            self.free_since_s is None else self.free_since_s, exiting_until=float(self.exiting_until),
            frozen=1.0 if self.frozen else 0.0, unease=float(self.unease))

    # -- what others ask of the fish (delegated to its collaborators) ------------------------------------
    @property
    def zone_radius_cm(self) -> float:
        return self.avoidance.zone_radius_cm()

    @property
    def start_box_present(self) -> bool:
        return self.box.box_present

    def calm_now(self) -> float:
        """ReplicaFollowing.calm_now."""
        return self.replica.calm_now()

    def interest_now(self) -> float:
        """ReplicaFollowing.interest_now."""
        return self.replica.interest_now()

    def exit_hazard_per_s(self, has_robot: bool, rx: float, ry: float) -> float:
        """StartBoxSides.exit_hazard_per_s."""
        return self.box_sides.exit_hazard_per_s(has_robot, rx, ry)

    # -- one control step --------------------------------------------------------------------------
    def step(self, has_robot: bool, rx: float, ry: float, rvx: float, rvy: float, r_heading: float) -> None:
        p = self.p
        self.t_s += p.dt_s
        if has_robot and not (self.in_box and self.box.box_present):
            self.avoidance.sense_the_robot(rx, ry, rvx, rvy)
        if self.wariness > 0.0:
            self.wariness *= p.w_decay
        if self.unease > 0.0 and self.free_since_s is not None:
            self.unease *= p.u_decay
        self.kick_left -= p.dt_s
        if self.kick_left <= 0.0:
            self._kick(has_robot, rx, ry, rvx, rvy, r_heading)
        self._coast()

    def _coast(self) -> None:
        """Between kicks: the spread turn, the coasting speed, the body's wobble, the move; the tank walls
        and the start box stop the fish."""
        p = self.p
        d = self.draws
        dt = p.dt_s
        x, y = self.x_cm, self.y_cm
        # heading: the kick's spread turn plus jitter
        h = self.heading_rad
        if self.turn_left > 0:
            h += self.turn_per_step
            self.turn_left -= 1
        if p.jitter > 0.0:
            h += p.jitter * d.normal()
        h = (h + _PI) % _TWO_PI - _PI
        v = self.speed_cm_s * p.decay
        self.speed_cm_s = v
        # body undulation: the body axis wobbles about the swimming direction, more at speed
        vw = v if v < p.wob_vmax else p.wob_vmax
        self.wobble_rad = p.wob_a * self.wobble_rad + (p.wob_rest + p.wob_speed * vw) * d.normal()
        nx = x + v * math.cos(h) * dt
        ny = y + v * math.sin(h) * dt
        lx, ly = p.lim_x, p.lim_y
        if nx > lx or nx < -lx or ny > ly or ny < -ly:
            nx, ny, h = slide_along_tank_wall(lx, ly, p.deflect, nx, ny, h)
        if self.box.box_present:
            nx, ny, h = self.box_sides.box_collide(x, y, nx, ny, h)
            nx, ny = self.box_sides.box_clear(nx, ny)
        self.x_cm, self.y_cm, self.heading_rad = nx, ny, h
        self.body_heading_rad = (h + self.wobble_rad + _PI) % _TWO_PI - _PI

    def nudge(self, dx_cm: float, dy_cm: float) -> bool:
        """Move by (dx, dy) after a body contact (controller.sim.hard_core), within the walls and not through
        the start box's wall (a push across it slides along it). False when a wall took most of the push."""
        p = self.p
        nx, ny = self.x_cm + dx_cm, self.y_cm + dy_cm
        lx, ly = p.lim_x, p.lim_y
        nx = lx if nx > lx else (-lx if nx < -lx else nx)
        ny = ly if ny > ly else (-ly if ny < -ly else ny)
        if self.box.box_present:
            kept = self.box_sides.keep_to_own_side(nx, ny)
            if kept is None:
                return False
            nx, ny = kept
        mx, my = nx - self.x_cm, ny - self.y_cm
        self.x_cm, self.y_cm = nx, ny
        return mx * mx + my * my > 0.25 * (dx_cm * dx_cm + dy_cm * dy_cm)

    # -- the kick ----------------------------------------------------------------------------------
    def _kick(self, has_robot: bool, rx: float, ry: float, rvx: float, rvy: float, r_heading: float) -> None:
        """A new burst: the next kick's time, the heading change (spread over ``turn_spread_s``) and the
        kick speed, from the named steps of the module docstring."""
        p = self.p
        d = self.draws
        t = self.t_s
        self.kick_left = kick_duration_s(p.tau_min, p.tau_mean, d.uniform(), d.uniform())
        self._pause_or_resume(t, has_robot and self.free_since_s is not None and not self.following)
        turn, v0 = self._wall_noise_and_speed()
        if len(self.school) > 1:
            turn, v0 = self._school_terms(turn, v0, t)
        inside = self.in_box and self.box.box_present
        if has_robot and t < self.flee_until:
            turn, v0 = self.avoidance.flee(turn, v0, rx, ry)
        if has_robot and not inside:
            turn, v0 = self.replica.respond_to_replica(turn, v0, rx, ry, rvx, rvy, r_heading, t)
        if inside and self.box.door_open:
            turn, v0 = self.box_sides.leave_the_box(turn, v0, has_robot, rx, ry, t)
        self.last_kick_t = t
        if turn > _PI:
            turn = _PI
        elif turn < -_PI:
            turn = -_PI
        n = p.turn_steps
        self.turn_left = n
        self.turn_per_step = turn / n
        self.speed_cm_s = v0

    def _pause_or_resume(self, t: float, idle: bool = False) -> None:
        """Pauses (the rule :func:`pause_or_resume`), the chance raised by each resting mate within
        ``wake_distance_cm`` (contagion). ``idle``: out of the box with the replica in the tank, not
        following it."""
        p = self.p
        p_rest = p.rest_p
        if len(self.school) > 1 and not self.resting:
            x, y = self.x_cm, self.y_cm
            for o in self.school:
                if o is not self and o.resting:
                    ox, oy = o.x_cm - x, o.y_cm - y
                    if ox * ox + oy * oy < self._wake_cm * self._wake_cm:
                        p_rest += self._rest_contagion
        d = self.draws
        self.resting, self.frozen, self.rest_until, self.active_until = pause_or_resume(
            t, idle, self.resting, self.frozen, self.rest_until, self.active_until, p_rest, p.rest_refractory,
            p.freeze, p.idle_rest_mean, p.rest_mean, p.idle_pause, d.rng, d.uniforms, d.idx)

    def _wall_noise_and_speed(self) -> tuple[float, float]:
        """The heading change from wall avoidance and noise (less noise near a wall), and the kick speed
        (log-normal about the fish's median; small while resting)."""
        p = self.p
        d = self.draws
        wall, rmin = self.walls.wall_sum(self.x_cm, self.y_cm, self.heading_rad)
        q = rmin / p.lw
        turn = wall + p.gr * (1.0 - p.alpha * math.exp(-q * q)) * d.normal()
        if self.resting:
            v0 = p.v_rest * math.exp(p.v_rest_sd * d.normal())
        else:
            v0 = p.v_kick * math.exp(p.v_kick_sd * d.normal())
        return turn, v0

    def _school_terms(self, turn: float, v0: float, t: float) -> tuple[float, float]:
        """Other fish: attraction, alignment and soft repulsion turn the fish, speed matching (speed up
        behind a mate, slow down ahead) and the brake before a body ahead scale the kick speed, and an
        active mate swimming off wakes a resting fish."""
        p = self.p
        d = self.draws
        x, y, h = self.x_cm, self.y_cm, self.heading_rad
        rep_range = p.rep_range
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
            if dd < rep_range:
                turn += repulsion_turn_rad(p.rep_gamma, rep_range, dd, psi)
                c = math.cos(psi)
                if c > 0.0:  # a body ahead: do not swim into it
                    brake *= 1.0 - self._rep_brake * (1.0 - dd / rep_range) * c
            q = (dd - self._d0) / self._la
            boost += math.cos(psi) * (q if q < 1.0 else 1.0)
            if self.resting and dd > self._wake_cm and not o.resting:
                self.resting = False
                self.active_until = t + p.rest_refractory
                v0 = p.v_kick * math.exp(p.v_kick_sd * d.normal())
        m = 1.0 + self._speed_match * boost  # max(0.2, m), written out
        v0 *= (m if m > 0.2 else 0.2) * (brake if brake > 0.0 else 0.0)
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
