"""A small discrete PID controller on plain floats (docs/method.md §7: the robot's low-level heading and speed control).

One ``update`` per control step; the integral is clamped (anti wind-up) and the derivative is taken on the
error. The controller's numbers live in one short list (layout ``PID_*``), which the rules
:func:`pid_update` and :func:`pid_reset` advance; the compiled engine runs the same rules on an array of
the same layout.
"""

from __future__ import annotations

from controller.rules import rule

# the layout of a PID's state: gains, integral limit, integral, previous error, fresh (1.0: no derivative yet)
PID_KP, PID_KI, PID_KD, PID_I_LIMIT, PID_INTEGRAL, PID_PREV_ERROR, PID_FRESH = range(7)
PID_SIZE = 7


@rule
def pid_update(pid, error: float, dt_s: float) -> float:
    """docs/method.md §7: u = kp e + ki sum(e dt) + kd (e - e_prev) / dt, |sum(e dt)| <= i_limit, no
    derivative on the first step after a reset; advances ``pid`` (layout PID_*)."""
    integral = pid[PID_INTEGRAL] + error * dt_s
    lim = pid[PID_I_LIMIT]
    if integral > lim:
        integral = lim
    elif integral < -lim:
        integral = -lim
    pid[PID_INTEGRAL] = integral
    deriv = 0.0 if pid[PID_FRESH] != 0.0 else (error - pid[PID_PREV_ERROR]) / dt_s
    pid[PID_FRESH] = 0.0
    pid[PID_PREV_ERROR] = error
    return pid[PID_KP] * error + pid[PID_KI] * integral + pid[PID_KD] * deriv


@rule
def pid_reset(pid) -> None:
    pid[PID_INTEGRAL] = 0.0
    pid[PID_PREV_ERROR] = 0.0
    pid[PID_FRESH] = 1.0


class PID:
    """u = kp * e + ki * sum(e * dt) + kd * (e - e_prev) / dt, with |sum(e * dt)| <= i_limit."""

    __slots__ = ("dt_s", "state")

    def __init__(self, kp: float, ki: float, kd: float, dt_s: float, i_limit: float = float("inf")) -> None:
        if dt_s <= 0:
            raise ValueError("dt_s must be positive")
        self.dt_s = float(dt_s)
        self.state = [float(kp), float(ki), float(kd), float(i_limit), 0.0, 0.0, 1.0]

    kp = property(lambda self: self.state[PID_KP])
    ki = property(lambda self: self.state[PID_KI])
    kd = property(lambda self: self.state[PID_KD])
    i_limit = property(lambda self: self.state[PID_I_LIMIT])
    integral = property(lambda self: self.state[PID_INTEGRAL])
    prev_error = property(lambda self: self.state[PID_PREV_ERROR])

    def reset(self) -> None:
        pid_reset(self.state)

    def update(self, error: float) -> float:
        return pid_update(self.state, error, self.dt_s)
