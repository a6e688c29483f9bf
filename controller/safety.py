"""Safety of the robot: hold it when tracking has been lost too long, and the emergency stop's hold.

The behaviour already holds the robot in a step without a pose it needs; this guard sits after it in
the control step (controller.loop.TrialRun.step) and holds the robot whatever the behaviour says once
the replica (always) or the fish (in the trial stage) has not been seen for ``robot.hold_when_lost_s``.
It is a pure function of the previous state, so the loop records when it starts and ends holding.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class LostTracking:
    """Since when (track time, s) a needed pose has been missing (None: everything seen) and whether
    the robot is held for it."""

    since_s: float | None = None
    holding: bool = False


SEEN = LostTracking()  # everything seen (frozen: one object for every step)


def lost_tracking(prev: LostTracking, seen: bool, t_s: float, hold_after_s: float) -> LostTracking:
    """The guard's next state: holding once a needed pose has been missing for ``hold_after_s`` or more
    (``t_s - since_s >= hold_after_s``), released in the first step it is seen again."""
    if seen:
        return SEEN
    since = t_s if prev.since_s is None else prev.since_s
    return LostTracking(since, t_s - since >= hold_after_s - 1e-9)


__all__ = ["SEEN", "LostTracking", "lost_tracking"]
