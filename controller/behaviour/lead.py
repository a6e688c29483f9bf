"""docs/method.md §6: the lead phase. Corner targets clockwise, 15 cm bursts, wait for the fish before each burst.

Positions in cm (world frame, y up). The lose rule (fish beyond 28 cm for more than 1 s) is the
machine's (``Behaviour._lead`` in behaviour/machine.py), because it changes the phase.
"""

from __future__ import annotations

import math

from controller.rules import rule



@rule
def lead_speed_cap_cm_s(v_max_cm_s: float, speed_factor: float, normaliser: float) -> float:
    """docs/method.md §6: the lead phase's speed cap v_max * 0.8717 / 1.2 = 21.79 cm/s (with v_max = 30 cm/s)."""
    return v_max_cm_s * speed_factor / normaliser


@rule
def first_corner_index(corners_cw: list[tuple[float, float]], rx: float, ry: float) -> int:
    """docs/method.md §6: the next corner clockwise (seen from above, y up) from the robot's position.

    The angles are taken about the tank centre. A corner exactly in the robot's direction counts as
    passed (the next one is chosen). ``corners_cw`` are listed clockwise.
    """
    theta_r = math.atan2(ry, rx)
    best, best_d = 0, math.inf
    two_pi = 2.0 * math.pi
    for k, (cx, cy) in enumerate(corners_cw):
        d = (theta_r - math.atan2(cy, cx)) % two_pi  # clockwise angle from the robot to the corner
        if d <= 1e-12:
            d = two_pi
        if d < best_d:
            best, best_d = k, d
    return best


@rule
def first_lead_corner(corners_cw: list[tuple[float, float]], rx: float, ry: float, fx: float, fy: float,
                      away: bool) -> int:
    """docs/method.md §6: the lead's first corner. The next corner clockwise from the robot
    (:func:`first_corner_index`); with ``away``, the first corner clockwise from that one whose direction from
    the robot makes an angle of at least 90 degrees with the direction to the fish at (fx, fy), so that the
    first burst does not drive at the fish (the next one when none does, or the fish's position is unknown)."""
    k = first_corner_index(corners_cw, rx, ry)
    if not away:
        return k
    qx = fx - rx
    qy = fy - ry
    if not (qx == qx and qy == qy):
        return k
    n = len(corners_cw)
    for j in range(n):
        i = (k + j) % n
        cx, cy = corners_cw[i]
        if (cx - rx) * qx + (cy - ry) * qy <= 0.0:
            return i
    return k


@rule
def burst_target(rx: float, ry: float, cx: float, cy: float, burst_cm: float) -> tuple[float, float, bool]:
    """docs/method.md §6: the point ``burst_cm`` (15 cm) along the line from the robot to the corner, or the corner
    itself if it is closer. Returns (x, y, is_corner)."""
    vx = cx - rx
    vy = cy - ry
    n = math.sqrt(vx * vx + vy * vy)
    if n <= burst_cm:
        return cx, cy, True
    k = burst_cm / n
    return rx + k * vx, ry + k * vy, False


# lead_target's outcome: the burst under way, a new burst started, waiting for the fish
LEAD_UNDER_WAY, LEAD_NEW_BURST, LEAD_WAITING = 0, 1, 2


@rule
def lead_target(corners_cw, corner_index: int, has_burst: bool, burst_x: float, burst_y: float,
                burst_is_corner: bool, rx: float, ry: float, fish_distance_cm: float, burst_cm: float,
                wait_within_cm: float, done_cm: float, lx: float, ly: float):
    """docs/method.md §6, one lead step: a burst ends when the robot is within ``done_cm`` of its target (a
    corner reached: on to the next one clockwise); the next burst starts as soon as the fish is within
    ``wait_within_cm``, until then the robot holds its target (with no burst yet: where it stands). Targets
    are clamped to |x| <= lx, |y| <= ly.

    Returns (x, y, corner index, burst is a corner, a corner was reached, outcome LEAD_*)."""
    reached = False
    if has_burst:
        dx = burst_x - rx
        dy = burst_y - ry
        if math.sqrt(dx * dx + dy * dy) > done_cm:
            return burst_x, burst_y, corner_index, burst_is_corner, reached, LEAD_UNDER_WAY
        if burst_is_corner:  # the corner is reached: on to the next one clockwise
            reached = True
            corner_index = (corner_index + 1) % len(corners_cw)
            burst_is_corner = False
    if fish_distance_cm <= wait_within_cm:
        cx, cy = corners_cw[corner_index]
        x, y, is_corner = burst_target(rx, ry, cx, cy, burst_cm)
        return (min(max(x, -lx), lx), min(max(y, -ly), ly), corner_index, is_corner, reached,
                LEAD_NEW_BURST)
    if not has_burst:  # hold where the lead phase began
        return min(max(rx, -lx), lx), min(max(ry, -ly), ly), corner_index, burst_is_corner, reached, LEAD_WAITING
    return burst_x, burst_y, corner_index, burst_is_corner, reached, LEAD_WAITING


@rule
def lead_transition(far_steps: int, dist_cm: float, wait_within_cm: float, lose_after_s: float,
                    dt_s: float) -> tuple[int, bool]:
    """docs/method.md §6 lose rule: (consecutive steps with the fish beyond ``wait_within_cm``, whether that
    has lasted more than ``lose_after_s``: back to APPROACH)."""
    if dist_cm > wait_within_cm:
        far_steps += 1
        return far_steps, far_steps * dt_s > lose_after_s
    return 0, False


class LeadState:
    """The lead phase's own state: which corner, the current burst, waiting or not.

    ``begin(rx, ry)`` at the start of each lead phase; then ``target(rx, ry, fish_distance_cm)`` each
    step returns the target. A burst ends when the robot is within ``done_cm`` of its target; the next
    burst starts as soon as the fish is within ``wait_within_cm`` (until then the robot holds its target).
    """

    __slots__ = ("corners", "burst_cm", "wait_within_cm", "done_cm", "first_away", "corner_index", "burst",
                 "burst_is_corner", "waiting", "corners_visited", "bursts", "_lx", "_ly")

    def __init__(self, corners_cw: list[tuple[float, float]], burst_cm: float, wait_within_cm: float, done_cm: float,
                 limits_cm: tuple[float, float] = (math.inf, math.inf), first_away: bool = False):
        """``limits_cm``: burst targets are clamped to |x| <= lx, |y| <= ly (the robot's target margin), so
        that a burst the machine clamps can still be reached."""
        self._lx, self._ly = float(limits_cm[0]), float(limits_cm[1])
        self.corners = [(float(x), float(y)) for x, y in corners_cw]
        self.burst_cm = float(burst_cm)
        self.wait_within_cm = float(wait_within_cm)
        self.done_cm = float(done_cm)
        self.first_away = bool(first_away)  # [lead] first_corner_away (first_lead_corner)
        self.corner_index = 0
        self.burst: tuple[float, float] | None = None
        self.burst_is_corner = False
        self.waiting = False
        self.corners_visited: list[int] = []  # corner indices reached, in order (record and tests)
        self.bursts = 0

    @property
    def corner(self) -> tuple[float, float]:
        return self.corners[self.corner_index]

    def begin(self, rx: float, ry: float, fx: float = math.nan, fy: float = math.nan) -> None:
        self.corner_index = first_lead_corner(self.corners, rx, ry, fx, fy, self.first_away)
        self.burst = None
        self.burst_is_corner = False
        self.waiting = False

    def target(self, rx: float, ry: float, fish_distance_cm: float) -> tuple[float, float]:
        burst = self.burst
        has_burst = burst is not None
        x, y, k, is_corner, reached, outcome = lead_target(
            self.corners, self.corner_index, has_burst, burst[0] if has_burst else 0.0,
            burst[1] if has_burst else 0.0, self.burst_is_corner, rx, ry, fish_distance_cm, self.burst_cm,
            self.wait_within_cm, self.done_cm, self._lx, self._ly)
        if outcome == LEAD_UNDER_WAY:
            return burst
        if reached:
            self.corners_visited.append(self.corner_index)
        self.corner_index = k
        self.burst_is_corner = is_corner
        if outcome == LEAD_NEW_BURST:
            self.waiting = False
            self.bursts += 1
        else:
            self.waiting = True
            if has_burst:
                return burst
        self.burst = burst = (x, y)
        return burst
