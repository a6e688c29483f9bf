"""Attraction to the replica (docs/method.md §11; docs/guppy-model.md "Replica: interest, following").

interest_now = interest0 * (floor + (1 - floor) exp(-t_free / habituation)) * calm, with calm = (1 - wariness)
(1 - unease)^p (controller.sim.avoidance). Following comes
in bouts, started at a rate x interest_now and ended at a rate x (1 - interest_now) while the replica is within
``replica_range_cm``. In a bout the fish is attracted to the replica, aligns with its motion and kicks fast
enough to catch up; outside a bout it keeps its distance (pushed away inside follow_distance + keep_away *
(1 - interest_now)) and is only weakly pulled from afar. Distances in cm, speeds in cm/s, rates per s.
"""

from __future__ import annotations

import math

from controller.rules import rule
from controller.sim.draws import next_uniform
from controller.sim.guppy_formulas import (
    alignment_turn_rad,
    attraction_turn_rad,
    bout_end_rate_per_s,
    bout_start_rate_per_s,
    calm,
    catch_up_kick_factor,
    interest,
    repulsion_turn_rad,
    replica_welcome,
)
from controller.sim.guppy_records import GuppyParams


class ReplicaFollowing:
    """The guppy's response to the replica at a kick: the interest, the following bouts, the attraction or
    the keeping away. A collaborator of SimulatedGuppy, given explicit references: the typed parameters
    ``p``, the fish whose state it reads (pose, ``t_s``, ``free_since_s``, ``wariness``, ``unease``,
    ``zone_factor``, ``resting``, ``frozen``, ``flee_until``, ``last_kick_t``) and writes (``following``,
    ``follow_bouts``, ``resting``), and its draws."""

    __slots__ = ("p", "fish", "draws")

    def __init__(self, p: GuppyParams, fish, draws) -> None:
        self.p = p
        self.fish = fish
        self.draws = draws

    def calm_now(self) -> float:
        """(1 - wariness) * (1 - unease)^p: how little the fish's encounters with the robot have unsettled it."""
        return calm(self.fish.wariness, self.fish.unease, self.p.u_power)

    def interest_now(self) -> float:
        """interest0 * (floor + (1 - floor) * exp(-t_free / habituation)) * calm; 0 inside the box."""
        f = self.fish
        if f.free_since_s is None:
            return 0.0
        p = self.p
        return interest(p.interest0, p.floor, p.hab, f.t_s - f.free_since_s, self.calm_now())

    def respond_to_replica(self, turn: float, v0: float, rx: float, ry: float, rvx: float, rvy: float,
                           r_heading: float, t: float) -> tuple[float, float]:
        """At a kick out of the box: the following bout starts or ends, a replica closer than the repulsion
        range pushes the heading away, and within ``replica_range_cm`` it attracts (turn, kick speed)."""
        p = self.p
        f = self.fish
        interest = self.interest_now()
        h = f.heading_rad
        ox, oy = rx - f.x_cm, ry - f.y_cm
        dd = math.sqrt(ox * ox + oy * oy) + 1e-9
        self.start_or_end_bout(dd, interest, t - f.last_kick_t, t)
        if not f.following:
            v0 *= 1.0 - p.w_slowing * f.wariness  # a frightened fish swims less
        if dd < p.rep_range:
            turn += repulsion_turn_rad(p.rep_gamma, p.rep_range, dd, math.atan2(oy, ox) - h)
        if dd < p.replica_range:
            w = replica_welcome(t, f.flee_until, f.wariness, f.unease, p.welcome_power, rvx, rvy, r_heading,
                                ox, oy, dd, p.welcome_speed, p.welcome_crossing)
            turn, v0 = self.attraction_to_replica(turn, v0, dd, math.atan2(oy, ox) - h, interest, rvx, rvy,
                                                  r_heading, w)
        return turn, v0

    def start_or_end_bout(self, dd: float, interest: float, elapsed: float, t: float) -> None:
        """A bout ends or starts (the rule :func:`bout_change`)."""
        p = self.p
        f = self.fish
        d = self.draws
        following, started = bout_change(
            f.following, dd, interest, elapsed, t, p.replica_range, p.follow_stop, p.follow_start,
            p.follow_power, p.join_gain, p.join_range, f.flee_until - p.flee_s, p.follow_pause, d.rng,
            d.uniforms, d.idx)
        f.following = following
        if started:
            f.follow_bouts += 1

    def attraction_to_replica(self, turn: float, v0: float, dd: float, psi: float, interest: float,
                              rvx: float, rvy: float, r_heading: float, welcome_now: float = 0.0) -> tuple[float, float]:
        """The rule :func:`replica_attraction` for this fish (a fish that swims off or catches up stops resting)."""
        p = self.p
        f = self.fish
        turn, v0, wake = replica_attraction(
            turn, v0, dd, psi, interest, rvx, rvy, r_heading, f.heading_rad, p.zone_r * f.zone_factor,
            f.following, f.resting, f.frozen, p.follow_d, p.keep_away, p.keep_gain, p.keep_speed, p.idle_gain,
            p.grep, p.garep, p.replica_range, p.follow_gain, p.follow_vmax, p.follow_match, welcome_now,
            p.welcome_gain, p.welcome_kick, p.follow_pace, p.decay, f.kick_left, p.dt_s)
        if wake:
            f.resting = False
        return turn, v0


@rule
def replica_attraction(turn: float, v0: float, dd: float, psi: float, interest: float, rvx: float, rvy: float,
                       r_heading: float, h: float, zone_cm: float, following: bool, resting: bool, frozen: bool,
                       follow_d: float, keep_away: float, keep_gain: float, keep_speed: float, idle_gain: float,
                       grep: float, garep: float, replica_range: float, follow_gain: float, follow_vmax: float,
                       follow_match: float, welcome_now: float = 0.0, welcome_gain: float = 0.0,
                       welcome_kick: float = 0.0, follow_pace: float = 0.0, decay: float = 1.0,
                       kick_left_s: float = 0.0, dt_s: float = 1.0) -> tuple[float, float, bool]:
    """docs/method.md §11: Calovi-form attraction and alignment towards the replica at distance ``dd``, bearing
    ``psi``: in a bout with equilibrium max(follow distance, zone) and a catch-up kick; outside a bout keeping
    away (turn off and swim off when too close) or weakly pulled, and, by a slow replica that welcomes it
    (``welcome_now``, guppy_formulas.welcome), pulled by ``welcome_gain`` x w and kicking at least
    ``welcome_kick`` x w towards it (waking from a pause, a freeze too). In a bout the catch-up speed is
    multiplied by guppy_formulas.catch_up_kick_factor(``follow_pace``, ``decay``, ``kick_left_s``, ``dt_s``)
    (the kick speed whose coasting gives that speed on average) before the cap ``follow_vmax``. Returns (turn, kick speed, whether the fish
    stops resting)."""
    wake = False
    rv2 = rvx * rvx + rvy * rvy
    if following:
        gain = 1.0
        d0 = follow_d if follow_d > zone_cm else zone_cm
    else:
        # outside a bout the fish keeps its distance, the more the less interested it is
        d0 = follow_d + keep_away * (1.0 - interest)
        if zone_cm > d0:
            d0 = zone_cm
        if dd < d0:
            gain = keep_gain * (1.0 - interest)
            keep = keep_speed * (1.0 - interest)
            if keep > v0 and not (resting and frozen):  # a freezing fish keeps still
                v0 = keep
                wake = True
        else:
            gain = idle_gain * interest + welcome_gain * welcome_now
            come = welcome_kick * welcome_now
            if come > v0 and math.cos(psi) > 0.0:
                v0 = come
                wake = True
    turn += gain * attraction_turn_rad(grep, d0, replica_range, dd, psi)
    if rv2 > 1.0:
        turn += gain * alignment_turn_rad(garep, replica_range, dd, r_heading - h)
    if following:
        # catch-up speed: follow_gain * |d - d0| + the replica's speed, at most follow_speed_max: a fish too
        # close to the replica drifts back to d0 as one too far catches up (it does not sit still)
        catch = (follow_gain * abs(dd - d0) + math.sqrt(rv2)) * catch_up_kick_factor(follow_pace, decay,
                                                                                     kick_left_s, dt_s)
        if catch > follow_vmax:
            catch = follow_vmax
        if dd > d0 and math.cos(psi) > 0.0 and catch > v0:
            v0 = catch
            wake = True
        elif catch < v0:
            # speed matching: a fish that has caught up does not swim faster than the replica needs
            v0 -= follow_match * (v0 - (catch if catch > 0.0 else 0.0))
    return turn, v0, wake


@rule
def bout_change(following: bool, dd: float, interest: float, elapsed_s: float, t: float, range_cm: float,
                stop_rate_per_s: float, start_rate_per_s: float, power: float, join_gain: float,
                join_range_cm: float, last_escape_t: float, pause_after_escape_s: float, rng, ubuf,
                idx) -> tuple[bool, bool]:
    """docs/method.md §11 following bouts, at a kick: a bout ends beyond ``range_cm`` or at its end rate; one
    starts within the range at its start rate (guppy_formulas.bout_end_rate_per_s / bout_start_rate_per_s;
    ``elapsed_s``: since the last kick), but not within ``pause_after_escape_s`` of the last escape.
    Returns (following, a bout started); the uniforms from the block ``ubuf``."""
    if following:
        if dd > range_cm or next_uniform(rng, ubuf, idx) < bout_end_rate_per_s(stop_rate_per_s, interest,
                                                                               power) * elapsed_s:
            return False, False
        return True, False
    if (dd < range_cm and t - last_escape_t >= pause_after_escape_s
            and next_uniform(rng, ubuf, idx) < bout_start_rate_per_s(start_rate_per_s, interest, power, join_gain,
                                                                     join_range_cm, dd) * elapsed_s):
        return True, True
    return False, False
