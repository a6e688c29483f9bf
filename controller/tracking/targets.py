"""The tracked targets (fish and the robot replica) and one frame's result, for controller.tracking.tracker.

A :class:`Target` carries a constant-velocity filter (cm, cm/s), the heading and turn rate (rad, rad/s), the
miss and contact counters and the body's learnt size and mass. Quality per target: 1.0 measured alone
(``Q_MEASURED``), 0.8 measured from a split blob (``Q_SPLIT``), 0.5 placed by a free end in an overlap
(``Q_ANCHORED``), 0.3 predicted (``Q_PREDICTED``), 0.0 lost (``Q_LOST``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from controller.world import Pose

FISH = "fish"
ROBOT = "robot"
Q_MEASURED, Q_SPLIT, Q_ANCHORED, Q_PREDICTED, Q_LOST = 1.0, 0.8, 0.5, 0.3, 0.0
_TWO_PI = 2 * math.pi


def wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def resolve_heading(axis_rad: float, prev_heading_rad: float, vx: float, vy: float, flip_count: int,
                    min_speed: float, flip_frames: int) -> tuple[float, int]:
    """Head and tail of a body whose axis is known mod pi: (heading, new flip count).

    The sense nearest the previous heading is kept (continuity); it flips only when the motion (v faster
    than ``min_speed``) has pointed against it, by more than ~107 degrees (v . h < -0.3 |v|), for
    ``flip_frames`` frames in a row (hysteresis).
    """
    h = axis_rad if math.cos(axis_rad - prev_heading_rad) >= 0 else wrap(axis_rad + math.pi)
    sp = math.hypot(vx, vy)
    if sp > min_speed and (vx * math.cos(h) + vy * math.sin(h)) < -0.3 * sp:
        flip_count += 1
        if flip_count >= flip_frames:
            return wrap(h + math.pi), 0
        return h, flip_count
    return h, 0


@dataclass(slots=True)
class Target:
    kind: str
    index: int
    length_cm: float
    x: float = 0.0
    y: float = 0.0
    vx: float = 0.0
    vy: float = 0.0
    heading: float = 0.0
    omega: float = 0.0  # turn rate, rad/s
    active: bool = False  # measured and not lost
    seen: bool = False  # ever measured
    missed: int = 0
    flip_count: int = 0
    occluded: int = 0  # frames carried through an overlap with another body
    front_px: float = 0.0  # centroid to snout along the heading, px (measured when alone)
    rear_px: float = 0.0  # centroid to tail tip
    half_width_px: float = 0.0
    n_measured: int = 0
    contact_frame: int = -(10**9)  # the last frame it was measured from a shared blob
    mass: float = 0.0  # running mean of the blob mass (m00) when measured alone
    area_px: float = 0.0  # running mean of the blob area when measured alone
    quality: float = Q_LOST
    t_last_s: float = 0.0  # time of the last measurement


@dataclass(slots=True)
class TrackResult:
    t_s: float
    fish: list[Pose | None]
    robot: Pose | None
    quality: float
    fish_quality: list[float]
    robot_quality: float
    full_frame: bool  # this frame was searched in full
    n_blobs: int = 0
    events: list[str] = field(default_factory=list)
