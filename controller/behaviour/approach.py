"""docs/method.md §5: the approach phase's target and speed cap, as pure functions of plain floats (cm, rad)."""

from __future__ import annotations

import math

from controller.rules import rule



@rule
def approach_side(fx: float, fy: float, heading_rad: float, rx: float, ry: float) -> float:
    """docs/method.md §5: s = +1 if the robot is left of the fish w.r.t. its heading, i.e.
    cross(heading_f, r - f) > 0 in the y-up world frame; else -1."""
    return _side(math.cos(heading_rad), math.sin(heading_rad), rx - fx, ry - fy)


@rule
def _side(cos_h: float, sin_h: float, vx: float, vy: float) -> float:
    """approach_side from the heading's cos/sin and v = r - f (approach_target has them already)."""
    return 1.0 if cos_h * vy - sin_h * vx > 0.0 else -1.0


@rule
def approach_target(
    fx: float,
    fy: float,
    heading_rad: float,
    rx: float,
    ry: float,
    carefulness: float,
    target_distance_cm: float,
    max_turn_rad: float,
) -> tuple[float, float]:
    """docs/method.md §5: tau_t = R(nu_t) (g_t - r_t) + r_t with nu_t = a_t * max_turn (pi/2) * s.

    g_t is ``target_distance_cm`` (6 cm) from the fish on the line from the fish towards the robot.
    When robot and fish coincide, that line is undefined and g_t lies ahead of the fish on its heading.
    Not clamped to the tank here (the machine clamps every target).
    """
    vx = rx - fx
    vy = ry - fy
    n = math.sqrt(vx * vx + vy * vy)
    ch = math.cos(heading_rad)
    sh = math.sin(heading_rad)
    if n > 0.0:
        ux = vx / n
        uy = vy / n
    else:
        ux = ch
        uy = sh
    gx = fx + target_distance_cm * ux
    gy = fy + target_distance_cm * uy
    nu = carefulness * max_turn_rad * _side(ch, sh, vx, vy)
    c = math.cos(nu)
    si = math.sin(nu)
    px = gx - rx
    py = gy - ry
    return (rx + c * px - si * py, ry + si * px + c * py)


@rule
def approach_speed_cap_cm_s(carefulness: float, v_max_cm_s: float, speed_base: float, normaliser: float) -> float:
    """docs/method.md §5: cap = v_max * s_t / 1.2 with s_t = 1 - a_t + s_c (s_c = 0.2).

    30 cm/s at a = 0, 16.8 cm/s at a = 0.528, 5 cm/s at a = 1.
    """
    return v_max_cm_s * (1.0 - carefulness + speed_base) / normaliser


@rule
def approach_transition(near_steps: int, dist_cm: float, comfort_cm: float, too_close_cm: float, lead_after_s: float,
                        dt_s: float) -> tuple[int, bool]:
    """docs/method.md §5 transition: (consecutive steps with the fish within ``comfort_cm``, whether that has
    lasted more than ``lead_after_s`` with the fish not closer than ``too_close_cm``: on to LEAD)."""
    if dist_cm <= comfort_cm:
        near_steps += 1
        return near_steps, near_steps * dt_s > lead_after_s and dist_cm >= too_close_cm
    return 0, False
