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
from controller.sim.population import GuppyTraits


class Avoidance:
    """The guppy's avoidance of the robot. Part of SimulatedGuppy (uses its pose, ``dt_s``, ``t_s``, the
    draws ``_d``, the wall term ``_wall_sum`` and the kick timing)."""

    def _init_avoidance(self, g, traits: GuppyTraits, dt: float) -> None:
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
        self._zone_speed = g.zone_escape_speed_cm_s
        self._v_esc = g.escape_speed_cm_s
        self._esc_sd = g.escape_heading_sd_rad
        self._esc_steps = max(1, int(round(g.escape_turn_s / dt)))
        self._refractory = g.escape_refractory_s
        self._flee_s = g.flee_duration_s
        self._flee_speed = g.flee_speed_cm_s
        self._w_gain = g.wariness_gain
        self._w_decay = math.exp(-dt / g.wariness_decay_s)
        self._w_sens = g.wariness_sensitisation
        self._u_gain = g.unease_gain_per_s
        self._u_range = g.unease_range_cm
        self._u_decay = math.exp(-dt / g.unease_decay_s)
        # state
        self.zone_factor = self._z0
        self.wariness = 0.0
        self.unease = g.unease_initial * (1.0 - traits.boldness)
        self.escapes = 0
        self._refr_left = 0.0
        self._flee_until = -1.0

    @property
    def zone_radius_cm(self) -> float:
        return self._zone_r * self.zone_factor

    def _sense_the_robot(self, rx: float, ry: float, rvx: float, rvy: float) -> None:
        """Every step, out of the box: the personal zone adapts (x zone_grow while the robot is inside and
        coming closer, else x zone_shrink), and (after the refractory time, within the threat range, the
        robot coming closer) the escape hazard may start an escape."""
        dx = self.x_cm - rx
        dy = self.y_cm - ry
        dist = math.sqrt(dx * dx + dy * dy) + 1e-9
        u = (rvx * dx + rvy * dy) / dist  # robot speed towards the fish
        # the personal zone grows while the robot is inside it and coming closer, else it shrinks
        z, in_zone = personal_zone_factor(self.zone_factor, dist, self._zone_r, u, self._intrusion, self._grow,
                                          self._shrink, self._zmin, self._zmax)
        self.zone_factor = z
        # unease: a robot coming closer faster than tolerated unsettles the fish
        if self._u_gain > 0.0 and not self.following:
            r = unsettling_rate_per_s(self._u_gain, u, self._tol, self._speed_scale, dist, self._u_range)
            if r > 0.0:
                self.unease = unease_after(self.unease, r, self.dt_s)
        # the escape hazard
        if self._refr_left > 0.0:
            self._refr_left -= self.dt_s
        elif dist < self._threat_range:
            if u > 0.0:
                directness = u / (math.sqrt(rvx * rvx + rvy * rvy) + 1e-9)
                hz = escape_hazard_per_s(self._esc_rate, self._zone_rate, 1.0 - dist / self._threat_range,
                                         u, self._tol, self._speed_scale, directness, self._dpow,
                                         z / self._z0, in_zone, self._w_sens, self.wariness, self._zone_speed)
                if hz > 0.0 and self._d.uniform() < hz * self.dt_s:
                    self._escape(dx, dy)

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

    def _flee(self, turn: float, v0: float, rx: float, ry: float) -> tuple[float, float]:
        """At a kick after an escape: half the turn away from the robot, and at least the flee speed."""
        away = math.atan2(self.y_cm - ry, self.x_cm - rx)
        turn = 0.5 * turn + 0.5 * wrap(away - self.heading_rad)
        vf = self._flee_speed * math.exp(self._v_kick_sd * self._d.normal())
        if vf > v0:
            v0 = vf
        return turn, v0
