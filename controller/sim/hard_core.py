"""The hard core of the simulated bodies (docs/method.md §11 groups, docs/guppy-model.md): no two overlap.

Each body (fish or replica) is a capsule along its body axis; after every step the world pushes
overlapping capsules apart (:func:`separate_bodies`), using the closest approach of two axes
(:func:`axis_gap_cm`). Distances in cm.
"""

from __future__ import annotations

import math

from controller.rules import rule



@rule
def axis_gap_cm(ax: float, ay: float, aux: float, auy: float, ah: float,
                bx: float, by: float, bux: float, buy: float, bh: float) -> tuple[float, float, float]:
    """Closest approach of two body axes (segments centre +- half length * unit direction).

    Returns (distance, ex, ey): ex, ey the unit vector from B's closest point towards A's (any unit vector
    when they cross). Clamped alternation of the two 1-D minimisations (Ericson 2005, 5.1.9)."""
    rx, ry = ax - bx, ay - by
    c = aux * bux + auy * buy
    d1 = aux * rx + auy * ry
    e1 = bux * rx + buy * ry
    den = 1.0 - c * c
    s = (c * e1 - d1) / den if den > 1e-9 else 0.0
    s = ah if s > ah else (-ah if s < -ah else s)
    t = e1 + s * c
    if t > bh or t < -bh:
        t = bh if t > bh else -bh
        s = t * c - d1
        s = ah if s > ah else (-ah if s < -ah else s)
    gx = rx + s * aux - t * bux
    gy = ry + s * auy - t * buy
    g = math.sqrt(gx * gx + gy * gy)
    if g < 1e-9:
        # axes cross: part them along the line between the centres (sideways to A's axis if they coincide)
        r = math.sqrt(rx * rx + ry * ry)
        if r > 1e-9:
            return 0.0, rx / r, ry / r
        return 0.0, -auy, aux
    return g, gx / g, gy / g


def separate_bodies(fish: list, robot_xyh: tuple[float, float, float] | None, robot_core: tuple[float, float],
                    max_push_cm: float = 1e9) -> int:
    """Hard core (docs/method.md §11 groups, docs/guppy-model.md): no two bodies overlap.

    Each body is a capsule along its body axis (half length ``core_half_cm``, radius ``core_radius_cm``).
    Overlapping fish are pushed apart along the line between their axes' closest points, half each; a fish
    overlapping the replica is pushed by the whole overlap (the robot is not moved). Pushes respect the
    walls and the start box (:meth:`SimulatedGuppy.nudge`). Only near pairs (centres closer than the two
    half lengths plus radii) are evaluated. A push is at most ``max_push_cm`` (a deep overlap, e.g. axes
    crossing, is undone over a few steps instead of a jump). Returns the number of contacts resolved."""
    box_on = len(fish) > 0 and fish[0].start_box_present
    contacts = _part_fish(fish, box_on, max_push_cm) if len(fish) > 1 else 0
    if robot_xyh is not None:
        contacts += _push_fish_off_replica(fish, box_on, robot_xyh, robot_core, max_push_cm)
    return contacts


def _part_fish(fish: list, box_on: bool, max_push_cm: float) -> int:
    """Fish-fish contacts: overlapping fish pushed apart, half each (all of it to one a wall blocks)."""
    n = len(fish)
    contacts = 0
    for i in range(n):
        a = fish[i]
        ar, ah = a.core_radius_cm, a.core_half_cm
        for j in range(i + 1, n):
            b = fish[j]
            if box_on and a.in_box != b.in_box:
                continue  # the box wall is between them
            reach = ah + b.core_half_cm + ar + b.core_radius_cm
            dx, dy = a.x_cm - b.x_cm, a.y_cm - b.y_cm
            if dx > reach or dx < -reach or dy > reach or dy < -reach:
                continue
            ha, hb = a.body_heading_rad, b.body_heading_rad
            g, ex, ey = axis_gap_cm(a.x_cm, a.y_cm, math.cos(ha), math.sin(ha), ah,
                                    b.x_cm, b.y_cm, math.cos(hb), math.sin(hb), b.core_half_cm)
            overlap = ar + b.core_radius_cm - g
            if overlap > 0.0:
                contacts += 1
                if overlap > max_push_cm:
                    overlap = max_push_cm
                half = 0.5 * overlap
                moved_a = a.nudge(half * ex, half * ey)
                moved_b = b.nudge(-half * ex, -half * ey)
                if not moved_a:  # blocked by a wall: the other takes the whole push
                    b.nudge(-half * ex, -half * ey)
                elif not moved_b:
                    a.nudge(half * ex, half * ey)
    return contacts


def _push_fish_off_replica(fish: list, box_on: bool, robot_xyh: tuple[float, float, float],
                           robot_core: tuple[float, float], max_push_cm: float) -> int:
    """Fish-replica contacts: a fish overlapping the replica takes the whole push (the robot is driven)."""
    contacts = 0
    rx, ry, rh = robot_xyh
    rr, rhl = robot_core
    rux = ruy = None  # the replica's axis, computed at the first fish near enough (most steps: none)
    for a in fish:
        if box_on and a.in_box:
            continue
        reach = a.core_half_cm + rhl + a.core_radius_cm + rr
        dx, dy = a.x_cm - rx, a.y_cm - ry
        if dx > reach or dx < -reach or dy > reach or dy < -reach:
            continue
        if rux is None:
            rux, ruy = math.cos(rh), math.sin(rh)
        ha = a.body_heading_rad
        g, ex, ey = axis_gap_cm(a.x_cm, a.y_cm, math.cos(ha), math.sin(ha), a.core_half_cm,
                                rx, ry, rux, ruy, rhl)
        overlap = a.core_radius_cm + rr - g
        if overlap > 0.0:
            contacts += 1
            if overlap > max_push_cm:
                overlap = max_push_cm
            a.nudge(overlap * ex, overlap * ey)
    return contacts
