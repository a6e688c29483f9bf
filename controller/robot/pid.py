"""A small discrete PID controller on plain floats (docs/method.md §7: the robot's low-level heading and speed control).

One ``update`` per control step; the integral is clamped (anti wind-up) and the derivative is taken on the
error. Everything is a float attribute so the call costs a few hundred nanoseconds.
"""

from __future__ import annotations


class PID:
    """u = kp * e + ki * sum(e * dt) + kd * (e - e_prev) / dt, with |sum(e * dt)| <= i_limit."""

    __slots__ = ("kp", "ki", "kd", "dt_s", "i_limit", "integral", "prev_error", "_fresh")

    def __init__(self, kp: float, ki: float, kd: float, dt_s: float, i_limit: float = float("inf")) -> None:
        if dt_s <= 0:
            raise ValueError("dt_s must be positive")
        self.kp, self.ki, self.kd = float(kp), float(ki), float(kd)
        self.dt_s = float(dt_s)
        self.i_limit = float(i_limit)
        self.integral = 0.0
        self.prev_error = 0.0
        self._fresh = True

    def reset(self) -> None:
        self.integral = 0.0
        self.prev_error = 0.0
        self._fresh = True

    def update(self, error: float) -> float:
        dt = self.dt_s
        integral = self.integral + error * dt
        lim = self.i_limit
        if integral > lim:
            integral = lim
        elif integral < -lim:
            integral = -lim
        self.integral = integral
        # no derivative kick on the first step after a reset
        deriv = 0.0 if self._fresh else (error - self.prev_error) / dt
        self._fresh = False
        self.prev_error = error
        return self.kp * error + self.ki * integral + self.kd * deriv
