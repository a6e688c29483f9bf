"""The simulated RoboFish robot: a differential drive that rotates towards its target, then drives (docs/method.md §7).

Per control step (dt from the configuration):

1. The target is clamped ``target_margin_cm`` inside the walls (docs/method.md §7).
2. Heading: the error e = wrap(bearing to target - heading) goes through the heading PID -> the wanted turn
   rate, limited to ``max_turn_rate_rad_s``.
3. Forward speed goal: 0 while |e| > ``rotate_first_rad`` (turn on the spot first); otherwise
   min(cap, v_stop(dist)) * cos(e), cap = min(command cap, ``speed_cap_cm_s``). The stopping ramp
   v_stop = sqrt(2 * decel * (dist - arrive - v * motor_lag)) is the speed from which a constant deceleration
   (a linear ramp in time) ends at the target.
4. The speed reference follows that goal on linear ramps in time (``accel_cm_s2`` up, ``decel_cm_s2`` down)
   and never exceeds the cap.
5. Speed PID (feed-forward reference + PID on the speed error) -> the mean wheel speed; the wheel speeds
   v_l, v_r = u -/+ omega * L / 2 are saturated at the top wheel speed (164 rpm * pi * 6.4 cm = 54.96 cm/s),
   keeping the turn and giving up forward speed first.
6. The motors follow their commands with a first-order lag (``motor_time_constant_s``).
7. Kinematics (:func:`body_velocity`): v = (v_l + v_r) / 2, omega = (v_r - v_l) / L, L = wheel distance;
   the pose is integrated at the mid-step heading; the body stays ``body_radius_cm`` inside the walls.

Plain floats throughout: one step costs a few microseconds.
"""

from __future__ import annotations

import math

from controller.config import RobotConfig, TanksideConfig
from controller.geometry import Tank
from controller.robot.pid import PID
from controller.world import Pose

_TWO_PI = 2.0 * math.pi


def body_velocity(v_left_cm_s: float, v_right_cm_s: float, wheel_distance_cm: float) -> tuple[float, float]:
    """docs/method.md §7 differential drive: wheel speeds -> (forward speed cm/s, turn rate rad/s, counter-clockwise)."""
    return (0.5 * (v_left_cm_s + v_right_cm_s), (v_right_cm_s - v_left_cm_s) / wheel_distance_cm)


def wheel_speeds(speed_cm_s: float, turn_rate_rad_s: float, wheel_distance_cm: float,
                 top_wheel_cm_s: float) -> tuple[float, float]:
    """Inverse of :func:`body_velocity`, saturated at the top wheel speed.

    The turn has priority: if a wheel would exceed ``top_wheel_cm_s`` the forward part is reduced first,
    then (if the turn alone is too fast) the turn as well.
    """
    half_turn = 0.5 * turn_rate_rad_s * wheel_distance_cm
    if abs(half_turn) > top_wheel_cm_s:
        half_turn = math.copysign(top_wheel_cm_s, half_turn)
    room = top_wheel_cm_s - abs(half_turn)
    if speed_cm_s > room:
        speed_cm_s = room
    elif speed_cm_s < -room:
        speed_cm_s = -room
    return (speed_cm_s - half_turn, speed_cm_s + half_turn)


def wheel_top_speed_cm_s(cfg: RobotConfig) -> float:
    """Top wheel rim speed: rpm / 60 * pi * diameter (164 rpm, 6.4 cm -> 54.96 cm/s)."""
    return cfg.top_wheel_rpm / 60.0 * math.pi * cfg.wheel_diameter_cm


class SimulatedRobot:
    """Differential-drive robot of docs/method.md §7; ``send`` like :class:`controller.robot.link.RobotLink`.

    Read the state from ``x_cm``, ``y_cm``, ``heading_rad``, ``speed_cm_s`` (forward), ``turn_rate_rad_s``,
    ``v_left_cm_s``, ``v_right_cm_s``; ``target_cm`` is the clamped target in use (None: holding still).
    """

    def __init__(self, cfg: TanksideConfig, tank: Tank, x_cm: float, y_cm: float, heading_rad: float) -> None:
        rc = cfg.robot
        dt = cfg.dt_s
        self.dt_s = dt
        self._tank = tank
        self._L = rc.wheel_distance_cm
        self._top_wheel = wheel_top_speed_cm_s(rc)
        self._cap_max = min(rc.speed_cap_cm_s, self._top_wheel)
        self._margin = rc.target_margin_cm
        self._lim_x = tank.half_width_cm - rc.target_margin_cm
        self._lim_y = tank.half_height_cm - rc.target_margin_cm
        self._body_x = tank.half_width_cm - rc.body_radius_cm
        self._body_y = tank.half_height_cm - rc.body_radius_cm
        self._accel_step = rc.accel_cm_s2 * dt
        self._decel_step = rc.decel_cm_s2 * dt
        self._two_decel = 2.0 * rc.decel_cm_s2
        self._lag_s = rc.motor_time_constant_s
        self._arrive = rc.arrive_cm
        self._rotate_first = rc.rotate_first_rad
        self._max_turn = rc.max_turn_rate_rad_s
        self._motor_alpha = 1.0 - math.exp(-dt / rc.motor_time_constant_s) if rc.motor_time_constant_s > 0 else 1.0
        self.heading_pid = PID(rc.heading_kp, rc.heading_ki, rc.heading_kd, dt, rc.heading_i_limit)
        self.speed_pid = PID(rc.speed_kp, rc.speed_ki, rc.speed_kd, dt, rc.speed_i_limit)
        self.body_length_cm = rc.body_length_cm

        self.x_cm, self.y_cm = self._clamp_body(float(x_cm), float(y_cm))
        self.heading_rad = (float(heading_rad) + math.pi) % _TWO_PI - math.pi
        self.speed_cm_s = 0.0
        self.turn_rate_rad_s = 0.0
        self.v_left_cm_s = 0.0
        self.v_right_cm_s = 0.0
        self.speed_ref_cm_s = 0.0
        self.target_cm: tuple[float, float] | None = None
        self.speed_cap_cm_s = 0.0

    # -- commands ------------------------------------------------------------------------------------
    def send(self, target_cm: tuple[float, float] | None, speed_cap_cm_s: float) -> None:
        """Next target (clamped inside the walls; None: hold still) and this step's speed cap (cm/s)."""
        if target_cm is None:
            self.target_cm = None
        else:
            tx, ty = target_cm[0], target_cm[1]
            lx, ly = self._lim_x, self._lim_y
            tx = lx if tx > lx else (-lx if tx < -lx else tx)
            ty = ly if ty > ly else (-ly if ty < -ly else ty)
            self.target_cm = (tx, ty)
        cap = float(speed_cap_cm_s)
        if not cap > 0.0:  # also NaN
            cap = 0.0
        self.speed_cap_cm_s = cap if cap < self._cap_max else self._cap_max

    def close(self) -> None:
        self.target_cm = None

    def pose(self) -> Pose:
        return Pose(self.x_cm, self.y_cm, self.heading_rad)

    def _clamp_body(self, x: float, y: float) -> tuple[float, float]:
        bx, by = self._body_x, self._body_y
        return (bx if x > bx else (-bx if x < -bx else x), by if y > by else (-by if y < -by else y))

    # -- one control step ----------------------------------------------------------------------------
    def step(self) -> None:
        dt = self.dt_s
        cap = self.speed_cap_cm_s
        target = self.target_cm
        h = self.heading_rad
        x, y = self.x_cm, self.y_cm
        if target is None:
            v_goal = 0.0
            omega_goal = 0.0
            self.heading_pid.reset()
        else:
            dx = target[0] - x
            dy = target[1] - y
            dist = math.hypot(dx, dy)
            if dist < self._arrive:
                v_goal = 0.0
                omega_goal = 0.0
                self.heading_pid.reset()
            else:
                e = (math.atan2(dy, dx) - h + math.pi) % _TWO_PI - math.pi
                omega_goal = self.heading_pid.update(e)
                mt = self._max_turn
                if omega_goal > mt:
                    omega_goal = mt
                elif omega_goal < -mt:
                    omega_goal = -mt
                if e > self._rotate_first or e < -self._rotate_first:
                    v_goal = 0.0  # rotate on the spot first
                else:
                    # stopping ramp: the speed at which a constant deceleration stops at the target
                    # (linear in time), allowing for the motor lag
                    room = dist - self._arrive - self.speed_cm_s * self._lag_s
                    v_stop = math.sqrt(self._two_decel * room) if room > 0.0 else 0.0
                    v_goal = (cap if cap < v_stop else v_stop) * math.cos(e)
        # linear ramps of the speed reference
        ref = self.speed_ref_cm_s
        if v_goal > ref:
            ref = min(v_goal, ref + self._accel_step)
        else:
            ref = max(v_goal, ref - self._decel_step)
        if ref > cap:
            ref = cap
        self.speed_ref_cm_s = ref
        # speed PID: feed-forward + correction; forward only, never above the cap
        if ref > 0.0:
            u = ref + self.speed_pid.update(ref - self.speed_cm_s)
            if u > cap:
                u = cap
            elif u < 0.0:
                u = 0.0
        else:
            u = 0.0
            self.speed_pid.reset()
        vl_cmd, vr_cmd = wheel_speeds(u, omega_goal, self._L, self._top_wheel)
        a = self._motor_alpha
        vl = self.v_left_cm_s + (vl_cmd - self.v_left_cm_s) * a
        vr = self.v_right_cm_s + (vr_cmd - self.v_right_cm_s) * a
        v = 0.5 * (vl + vr)
        if v > cap:  # the cap is a hard limit: shift both wheels, keep the turn
            vl -= v - cap
            vr -= v - cap
            v = cap
        omega = (vr - vl) / self._L
        self.v_left_cm_s, self.v_right_cm_s = vl, vr
        self.speed_cm_s, self.turn_rate_rad_s = v, omega
        hm = h + 0.5 * omega * dt
        x += v * math.cos(hm) * dt
        y += v * math.sin(hm) * dt
        bx, by = self._body_x, self._body_y
        self.x_cm = bx if x > bx else (-bx if x < -bx else x)
        self.y_cm = by if y > by else (-by if y < -by else y)
        self.heading_rad = (h + omega * dt + math.pi) % _TWO_PI - math.pi
