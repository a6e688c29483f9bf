"""The simulated guppy's formulas (docs/method.md §11, docs/guppy-model.md): small pure functions.

Angles in rad, distances in cm, speeds in cm/s, rates per s. Gains come from cfg.guppy.

- kick duration  tau = tau_min - (tau_mean - tau_min) / 2 * ln(u1 u2)                    (Calovi 2018)
- wall term      gamma_w * exp(-(r_w / l_w)^2) * sin(theta_w) * (1 + eps_w cos 2 theta_w), summed over the
                 walls; theta_w = heading - direction to the wall                          (Calovi 2018)
- attraction     gamma_a * (d - d0) / d0 / (1 + (d / l_a)^2) * sin(psi)     psi = bearing of the other fish
- alignment      gamma_al * exp(-(d / l_al)^2) * sin(phi_j - phi)
- repulsion      -gamma_r * (1 - d / range) * sin(psi) for d < range
- escape hazard  rate * closeness^2 * max(0, u - tolerance) / speed_scale * directness^k * (z / z0)
                 * (1 + sens * wariness)  + zone_rate * directness * min(1, u / zone_speed) (robot inside
                 the personal zone; the last factor is 1 when zone_speed is 0)
                 u = robot speed towards the fish, directness = u / |v_robot|, closeness = 1 - d / range.
- unease         dU/dt = r (1 - U), r = gain * (u - tolerance) / speed_scale * (1 - d / range) for u > tolerance
                 and d < range (0 otherwise), solved exactly per step; the unease decays over unease_decay_s
                 and lowers the interest by the factor (1 - U)^p.
- following bout start rate  follow_start * i^k * (1 + join * max(0, 1 - d / join_range));  end rate  follow_stop * (1 - i) / max(i, 0.01)^(k - 1)
                 i = interest_now, k = follow_interest_power (k = 1: start ~ i, end ~ 1 - i; larger k: a fish
                 of little interest follows rarely and briefly).
"""

from __future__ import annotations

import math

from controller.rules import rule


_PI = math.pi
_TWO_PI = 2.0 * math.pi


@rule
def wrap(a: float) -> float:
    return (a + _PI) % _TWO_PI - _PI


@rule
def kick_duration_s(tau_min_s: float, tau_mean_s: float, u1: float, u2: float) -> float:
    """docs/method.md §11 (Calovi 2018): tau = tau_min - (tau_mean - tau_min) / 2 * ln(u1 u2), u1, u2 in (0, 1]."""
    return tau_min_s - 0.5 * (tau_mean_s - tau_min_s) * math.log(u1 * u2)


@rule
def wall_turn_rad(gamma: float, length_cm: float, epsilon: float, r_w_cm: float, theta_w_rad: float) -> float:
    """docs/method.md §11 wall term: gamma * exp(-(r_w/l_w)^2) * sin(theta_w) * (1 + eps cos 2 theta_w).

    theta_w = heading - direction towards the wall; a positive result turns counter-clockwise (away from a
    wall on the right).
    """
    q = r_w_cm / length_cm
    return gamma * math.exp(-q * q) * math.sin(theta_w_rad) * (1.0 + epsilon * math.cos(2.0 * theta_w_rad))


@rule
def attraction_turn_rad(gamma: float, d0_cm: float, length_cm: float, d_cm: float, psi_rad: float) -> float:
    """Calovi-form attraction: gamma * (d - d0)/d0 / (1 + (d/l)^2) * sin(psi); repulsive below d0."""
    q = d_cm / length_cm
    return gamma * (d_cm - d0_cm) / d0_cm / (1.0 + q * q) * math.sin(psi_rad)


@rule
def alignment_turn_rad(gamma: float, length_cm: float, d_cm: float, dphi_rad: float) -> float:
    """Calovi-form alignment: gamma * exp(-(d/l)^2) * sin(phi_other - phi)."""
    q = d_cm / length_cm
    return gamma * math.exp(-q * q) * math.sin(dphi_rad)


@rule
def repulsion_turn_rad(gamma: float, range_cm: float, d_cm: float, psi_rad: float) -> float:
    """Soft body-body repulsion at a kick: -gamma * (1 - d / range) * sin(psi) for d < range, else 0.

    psi = bearing of the other body relative to the heading; the fish turns away from a body beside it
    (one straight ahead is left to the hard core, :func:`separate_bodies`)."""
    if d_cm >= range_cm:
        return 0.0
    return -gamma * (1.0 - d_cm / range_cm) * math.sin(psi_rad)



@rule
def escape_hazard_per_s(rate_per_s: float, zone_rate_per_s: float, closeness: float, approach_cm_s: float,
                        tolerance_cm_s: float, speed_scale_cm_s: float, directness: float, power: float,
                        zone_ratio: float, in_zone: bool, sensitisation: float, wariness: float,
                        zone_speed_cm_s: float = 0.0, following: bool = False, follow_factor: float = 1.0) -> float:
    """The escape hazard (1/s) of docs/method.md §11's avoidance: faster, closer, more head-on -> more likely.

    rate * closeness^2 * max(0, u - tol)/scale * directness^power * zone_ratio * (1 + sens * wariness)
    + zone_rate * directness * min(1, u / zone_speed) when the robot is inside the personal zone (the factor
    is 1 when zone_speed is 0): a replica creeping into the zone frightens less than one driving in.
    directness in [0, 1]. In a following bout (``following``) the hazard is x ``follow_factor`` ([guppy]
    follow_escape_factor: 1, as outside a bout; 0, a following fish does not flee its leader).
    """
    if directness <= 0.0:
        return 0.0
    excess = approach_cm_s - tolerance_cm_s
    h = 0.0
    if excess > 0.0:
        h = (rate_per_s * closeness * closeness * excess / speed_scale_cm_s * directness ** power
             * zone_ratio)
    if in_zone:
        pace = 1.0
        if zone_speed_cm_s > 0.0 and approach_cm_s < zone_speed_cm_s:
            pace = approach_cm_s / zone_speed_cm_s
        h += zone_rate_per_s * directness * pace
    h *= 1.0 + sensitisation * wariness
    return h * follow_factor if following else h


@rule
def unsettling_rate_per_s(gain_per_s: float, approach_cm_s: float, tolerance_cm_s: float,
                          speed_scale_cm_s: float, d_cm: float, range_cm: float) -> float:
    """docs/method.md §11: how fast a robot coming closer faster than the fish tolerates unsettles it,
    r = gain * (u - tol) / scale * (1 - d / range) (per s; 0 when u <= tol or d >= range)."""
    excess = approach_cm_s - tolerance_cm_s
    if excess <= 0.0 or d_cm >= range_cm:
        return 0.0
    return gain_per_s * excess / speed_scale_cm_s * (1.0 - d_cm / range_cm)


@rule
def unease_after(unease: float, rate_per_s: float, dt_s: float) -> float:
    """docs/method.md §11: dU/dt = r (1 - U) over one step, solved exactly: 1 - (1 - U) exp(-r dt) (stays
    below 1 however fast the robot)."""
    return 1.0 - (1.0 - unease) * math.exp(-rate_per_s * dt_s)


@rule
def calm(wariness: float, unease: float, power: float) -> float:
    """docs/method.md §11: the fish's calm, (1 - wariness) (1 - unease)^power; it multiplies the interest."""
    return (1.0 - wariness) * (1.0 - unease) ** power


@rule
def welcome(wariness: float, unease: float, unease_power: float, robot_speed_cm_s: float,
            welcome_speed_cm_s: float, facing: float, crossing_power: float) -> float:
    """docs/method.md §11 welcome: a replica slower than ``welcome_speed_cm_s`` and turned across the fish (not
    facing it or away from it) invites a fish at ease to swim up to it:

        (1 - wariness) (1 - unease)^unease_power * max(0, 1 - v / welcome_speed) * (1 - |facing|)^crossing_power

    ``facing``: the cosine of the angle between the replica's heading and its bearing to the fish (1: it faces
    the fish, -1: it faces away, as when it leads). 0 when welcome_speed is 0."""
    if welcome_speed_cm_s <= 0.0:
        return 0.0
    w = 1.0 - robot_speed_cm_s / welcome_speed_cm_s
    if w <= 0.0:
        return 0.0
    w *= max(0.0, 1.0 - abs(facing)) ** crossing_power
    return calm(wariness, unease, unease_power) * w


@rule
def replica_welcome(t_s: float, flee_until_s: float, wariness: float, unease: float, unease_power: float,
                    rvx_cm_s: float, rvy_cm_s: float, r_heading_rad: float, ox_cm: float, oy_cm: float, dd_cm: float,
                    welcome_speed_cm_s: float, crossing_power: float) -> float:
    """The :func:`welcome` of the replica at (ox_cm, oy_cm) from the fish (distance dd_cm), moving at
    (rvx_cm_s, rvy_cm_s) with heading r_heading_rad: 0 while the fish flees (t_s < flee_until_s) or with the
    welcome off (welcome_speed_cm_s 0), before its speed and facing are worked out."""
    if welcome_speed_cm_s <= 0.0 or t_s < flee_until_s:
        return 0.0
    facing = -(math.cos(r_heading_rad) * ox_cm + math.sin(r_heading_rad) * oy_cm) / dd_cm
    return welcome(wariness, unease, unease_power, math.sqrt(rvx_cm_s * rvx_cm_s + rvy_cm_s * rvy_cm_s),
                   welcome_speed_cm_s, facing, crossing_power)


@rule
def catch_up_kick_factor(pace: float, decay: float, kick_s: float, dt_s: float) -> float:
    """docs/method.md §11 following: the factor from the catch-up speed (the mean speed a following fish needs)
    to its kick speed. Between kicks the speed coasts down by ``decay`` per step, so over a kick of ``kick_s``
    (n = kick_s / dt_s steps) the mean speed is the kick speed x m, m = decay (1 - decay^n) / (n (1 - decay));
    the factor is 1 / (1 - pace + pace m): with ``pace`` 1 the fish keeps a replica's pace on average, with 0
    its kick speed is the catch-up speed (it falls behind a replica moving steadily)."""
    if pace <= 0.0:
        return 1.0
    n = kick_s / dt_s
    if n < 1.0:
        n = 1.0
    m = decay * (1.0 - decay ** n) / (n * (1.0 - decay)) if decay < 1.0 else 1.0
    return 1.0 / (1.0 - pace + pace * m)


@rule
def bout_start_rate_per_s(rate_per_s: float, interest: float, power: float, join_gain: float = 0.0,
                          join_range_cm: float = 1.0, d_cm: float = 1.0) -> float:
    """docs/method.md §11: a following bout starts at follow_start * i^k * (1 + join * max(0, 1 - d / range))
    (i = interest now, k = power, d = distance to the replica): a replica that has come close invites joining it."""
    near = 1.0 - d_cm / join_range_cm
    return rate_per_s * interest ** power * (1.0 + join_gain * (near if near > 0.0 else 0.0))


@rule
def bout_end_rate_per_s(rate_per_s: float, interest: float, power: float) -> float:
    """docs/method.md §11: a following bout ends at follow_stop * (1 - i) / max(i, 0.01)^(k - 1)."""
    return rate_per_s * (1.0 - interest) / (interest if interest > 0.01 else 0.01) ** (power - 1.0)


@rule
def thigmotaxis_turn_rad(half_width_cm: float, half_height_cm: float, gamma: float, distance_cm: float, x: float,
                         y: float, h: float, rmin: float) -> float:
    """Far from the walls (beyond ``distance_cm``, rmin the nearest wall's distance), a turn towards the
    nearest one: gamma * min(1, (rmin - d) / d) * sin(direction of that wall - heading)."""
    if rmin == half_width_cm - x:
        wd = 0.0
    elif rmin == half_width_cm + x:
        wd = _PI
    elif rmin == half_height_cm - y:
        wd = 0.5 * _PI
    else:
        wd = -0.5 * _PI
    excess = (rmin - distance_cm) / distance_cm
    return gamma * (excess if excess < 1.0 else 1.0) * math.sin(wd - h)


@rule
def tank_wall_sum(half_width_cm: float, half_height_cm: float, gamma: float, length_cm: float, epsilon: float,
                  thig_gamma: float, thig_distance_cm: float, x: float, y: float, h: float) -> tuple[float, float]:
    """docs/method.md §11: (the wall term summed over the four tank walls within 3 l_w, plus thigmotaxis;
    the nearest wall's distance)."""
    reach = 3.0 * length_cm
    turn = 0.0
    rmin = 1e9
    # (distance, direction towards the wall) for x = +hw, x = -hw, y = +hh, y = -hh
    r = half_width_cm - x
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gamma, length_cm, epsilon, r, wrap(h))
    r = half_width_cm + x
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gamma, length_cm, epsilon, r, wrap(h - _PI))
    r = half_height_cm - y
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gamma, length_cm, epsilon, r, wrap(h - 0.5 * _PI))
    r = half_height_cm + y
    if r < rmin:
        rmin = r
    if r < reach:
        turn += wall_turn_rad(gamma, length_cm, epsilon, r, wrap(h + 0.5 * _PI))
    if thig_gamma > 0.0 and rmin > thig_distance_cm:
        turn += thigmotaxis_turn_rad(half_width_cm, half_height_cm, thig_gamma, thig_distance_cm, x, y, h, rmin)
    return turn, rmin


@rule
def slide_along_tank_wall(lim_x_cm: float, lim_y_cm: float, deflect_rad: float, nx: float, ny: float,
                          h: float) -> tuple[float, float, float]:
    """Stop at the tank wall and slide along it: the new heading runs along the wall, turned ``deflect_rad``
    away from it."""
    if nx > lim_x_cm or nx < -lim_x_cm:
        away = -1.0 if nx > 0.0 else 1.0  # +x side: turn towards -x
        up = math.sin(h) >= 0.0
        nx = lim_x_cm if nx > lim_x_cm else -lim_x_cm
        h = (0.5 * _PI if up else -0.5 * _PI) + (-away if up else away) * deflect_rad
    if ny > lim_y_cm or ny < -lim_y_cm:
        away = -1.0 if ny > 0.0 else 1.0
        right = math.cos(h) >= 0.0
        ny = lim_y_cm if ny > lim_y_cm else -lim_y_cm
        h = (0.0 if right else _PI) + (away if right else -away) * deflect_rad
    return nx, ny, h


@rule
def personal_zone_factor(z: float, dist_cm: float, zone_radius_cm: float, approach_cm_s: float,
                         intrusion_cm_s: float, grow: float, shrink: float, z_min: float,
                         z_max: float) -> tuple[float, bool]:
    """docs/method.md §11 personal zone (gym-guppy): (the zone factor after this step, whether the robot was
    inside the zone): x grow while the robot is inside and coming closer faster than ``intrusion_cm_s``,
    else x shrink, within [z_min, z_max]."""
    in_zone = dist_cm < zone_radius_cm * z
    if in_zone and approach_cm_s > intrusion_cm_s:
        z *= grow
        if z > z_max:
            z = z_max
    else:
        z *= shrink
        if z < z_min:
            z = z_min
    return z, in_zone


@rule
def interest(interest0: float, floor: float, habituation_s: float, t_free_s: float, calm_now: float) -> float:
    """docs/method.md §11: interest0 * (floor + (1 - floor) * exp(-t_free / habituation)) * calm."""
    fade = floor + (1.0 - floor) * math.exp(-t_free_s / habituation_s)
    return interest0 * fade * calm_now
