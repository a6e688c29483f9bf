"""Avoidance of the replica by the simulated guppy (docs/method.md §11; docs/guppy-model.md "Avoidance").

Every step the robot's approach feeds the personal zone (gym-guppy: x zone_grow per step while the robot is
inside and coming closer, x zone_shrink otherwise) and an escape hazard. An escape is a fast start away from
the robot, then ``flee_duration_s`` of fast kicks away from it; it raises the wariness, which decays slowly,
sensitises later escapes and lowers the interest in the replica. Outside a following bout a robot coming
closer faster than the fish tolerates also unsettles it (the unease, dU/dt = r (1 - U), fading over
``unease_decay_s``), escape or not: the fish's calm (1 - wariness)(1 - unease)^p multiplies its interest.
Distances in cm, speeds in cm/s.
"""

from __future__ import annotations

import math

from controller.sim.guppy_formulas import (
    escape_hazard_per_s,
    kick_duration_s,
    personal_zone_factor,
    unease_after,
    unsettling_rate_per_s,
    wrap,
)
from controller.sim.guppy_records import GuppyParams


class Avoidance:
    """The guppy's avoidance of the robot: the personal zone, the unease, the escape hazard, the escape and
    the flight after it. A collaborator of SimulatedGuppy, given explicit references: the typed parameters
    ``p``, the fish whose state it reads (pose, ``t_s``, ``dt_s``, ``following``) and writes (``zone_factor``,
    ``unease``, ``wariness``, ``refr_left``, ``flee_until``, ``escapes`` and, at an escape, the turn, speed,
    ``kick_left``, ``resting``, ``following``), its draws and its walls (``wall_sum``, the turn at an escape)."""

    __slots__ = ("p", "fish", "draws", "walls")

    def __init__(self, p: GuppyParams, fish, draws, walls) -> None:
        self.p = p
        self.fish = fish
        self.draws = draws
        self.walls = walls

    def zone_radius_cm(self) -> float:
        return self.p.zone_r * self.fish.zone_factor

    def sense_the_robot(self, rx: float, ry: float, rvx: float, rvy: float) -> None:
        """Every step, out of the box: the personal zone adapts (x zone_grow while the robot is inside and
        coming closer, else x zone_shrink), and (after the refractory time, within the threat range, the
        robot coming closer) the escape hazard may start an escape."""
        p = self.p
        f = self.fish
        dx = f.x_cm - rx
        dy = f.y_cm - ry
        dist = math.sqrt(dx * dx + dy * dy) + 1e-9
        u = (rvx * dx + rvy * dy) / dist  # robot speed towards the fish
        # the personal zone grows while the robot is inside it and coming closer, else it shrinks
        z, in_zone = personal_zone_factor(f.zone_factor, dist, p.zone_r, u, p.intrusion, p.grow, p.shrink,
                                          p.zmin, p.zmax)
        f.zone_factor = z
        # unease: a robot coming closer faster than tolerated unsettles the fish
        if p.u_gain > 0.0 and not f.following:
            r = unsettling_rate_per_s(p.u_gain, u, p.tol, p.speed_scale, dist, p.u_range)
            if r > 0.0:
                f.unease = unease_after(f.unease, r, p.dt_s)
        # the escape hazard
        if f.refr_left > 0.0:
            f.refr_left -= p.dt_s
        elif dist < p.threat_range:
            if u > 0.0:
                directness = u / (math.sqrt(rvx * rvx + rvy * rvy) + 1e-9)
                hz = escape_hazard_per_s(p.esc_rate, p.zone_rate, 1.0 - dist / p.threat_range, u, p.tol,
                                         p.speed_scale, directness, p.dpow, z / p.z0, in_zone, p.w_sens,
                                         f.wariness, p.zone_speed, f.following, p.follow_esc)
                if hz > 0.0 and self.draws.uniform() < hz * p.dt_s:
                    self.escape(dx, dy)

    def escape(self, dx: float, dy: float) -> None:
        """A fast start away from the robot (dx, dy = fish - robot)."""
        p = self.p
        f = self.fish
        d = self.draws
        away = math.atan2(dy, dx) + p.esc_sd * d.normal()
        turn = wrap(away - f.heading_rad) + self.walls.wall_sum(f.x_cm, f.y_cm, away)[0]
        f.turn_left = p.esc_steps
        f.turn_per_step = turn / p.esc_steps
        f.speed_cm_s = p.v_esc * math.exp(0.2 * d.normal())
        f.kick_left = kick_duration_s(p.tau_min, p.tau_mean, d.uniform(), d.uniform())
        f.refr_left = p.refractory
        f.flee_until = f.t_s + p.flee_s
        f.wariness += p.w_gain * (1.0 - f.wariness)
        f.resting = False
        f.following = False
        f.escapes += 1

    def flee(self, turn: float, v0: float, rx: float, ry: float) -> tuple[float, float]:
        """At a kick after an escape: half the turn away from the robot, and at least the flee speed."""
        f = self.fish
        away = math.atan2(f.y_cm - ry, f.x_cm - rx)
        turn = 0.5 * turn + 0.5 * wrap(away - f.heading_rad)
        vf = self.p.flee_speed * math.exp(self.p.v_kick_sd * self.draws.normal())
        if vf > v0:
            v0 = vf
        return turn, v0
