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

Plain floats throughout: one step costs a few microseconds. The step is the rule :func:`robot_step` over
the robot's parameters (:class:`RobotParams`), its state (a list of layout ``RS_*``) and its two PIDs; the
compiled engine runs the same rule on arrays of the same layouts.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from controller.config import RobotConfig, TanksideConfig
from controller.geometry import Tank
from controller.robot.pid import PID, pid_reset, pid_update
from controller.rules import rule, rule_with_twin
from controller.world import Pose


_TWO_PI = 2.0 * math.pi


@rule
def body_velocity(v_left_cm_s: float, v_right_cm_s: float, wheel_distance_cm: float) -> tuple[float, float]:
    """docs/method.md §7 differential drive: wheel speeds -> (forward speed cm/s, turn rate rad/s, counter-clockwise)."""
    return (0.5 * (v_left_cm_s + v_right_cm_s), (v_right_cm_s - v_left_cm_s) / wheel_distance_cm)


@rule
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


class RobotParams(NamedTuple):
    """The simulated robot's parameters as :func:`robot_step` uses them (cm, s, rad; from cfg.robot, the tank, dt)."""

    dt_s: float
    wheel_distance_cm: float
    top_wheel_cm_s: float
    cap_max_cm_s: float
    lim_x_cm: float  # targets are clamped to |x| <= lim_x_cm, |y| <= lim_y_cm
    lim_y_cm: float
    body_x_cm: float  # the body's centre stays within |x| <= body_x_cm, |y| <= body_y_cm
    body_y_cm: float
    accel_step_cm_s: float  # the speed reference's ramps per step
    decel_step_cm_s: float
    two_decel_cm_s2: float
    lag_s: float
    arrive_cm: float
    rotate_first_rad: float
    max_turn_rad_s: float
    motor_alpha: float  # the motors' first-order lag per step


def robot_params(cfg: TanksideConfig, tank: Tank) -> RobotParams:
    """docs/method.md §7: the robot's parameters from the configuration and the tank."""
    rc = cfg.robot
    dt = cfg.dt_s
    top = wheel_top_speed_cm_s(rc)
    tau = rc.motor_time_constant_s
    return RobotParams(
        dt_s=dt, wheel_distance_cm=rc.wheel_distance_cm, top_wheel_cm_s=top,
        cap_max_cm_s=min(rc.speed_cap_cm_s, top),
        lim_x_cm=tank.half_width_cm - rc.target_margin_cm, lim_y_cm=tank.half_height_cm - rc.target_margin_cm,
        body_x_cm=tank.half_width_cm - rc.body_radius_cm, body_y_cm=tank.half_height_cm - rc.body_radius_cm,
        accel_step_cm_s=rc.accel_cm_s2 * dt, decel_step_cm_s=rc.decel_cm_s2 * dt,
        two_decel_cm_s2=2.0 * rc.decel_cm_s2, lag_s=tau, arrive_cm=rc.arrive_cm,
        rotate_first_rad=rc.rotate_first_rad, max_turn_rad_s=rc.max_turn_rate_rad_s,
        motor_alpha=1.0 - math.exp(-dt / tau) if tau > 0 else 1.0)


# the layout of the robot's state
RS_X, RS_Y, RS_HEADING, RS_SPEED, RS_V_LEFT, RS_V_RIGHT, RS_SPEED_REF, RS_TURN_RATE = range(8)
ROBOT_STATE_SIZE = 8


@rule_with_twin("controller.sim.engine.hypot:cpython_hypot")
def distance_cm(dx_cm: float, dy_cm: float) -> float:
    """sqrt(dx^2 + dy^2) as CPython's math.hypot (the compiled engine runs CPython's algorithm: the same bits)."""
    return math.hypot(dx_cm, dy_cm)


@rule
def clamp_target(p: RobotParams, tx: float, ty: float) -> tuple[float, float]:
    """docs/method.md §7 step 1: the target ``target_margin_cm`` inside the walls."""
    lx = p.lim_x_cm
    ly = p.lim_y_cm
    return (lx if tx > lx else (-lx if tx < -lx else tx), ly if ty > ly else (-ly if ty < -ly else ty))


@rule
def clamp_cap(p: RobotParams, cap_cm_s: float) -> float:
    """The step's speed cap: at most cap_max_cm_s, 0 for a negative or NaN cap."""
    if not cap_cm_s > 0.0:  # also NaN
        cap_cm_s = 0.0
    return cap_cm_s if cap_cm_s < p.cap_max_cm_s else p.cap_max_cm_s


@rule
def _goals(p: RobotParams, s, hpid, has_target: bool, tx: float, ty: float, cap: float) -> tuple[float, float]:
    """docs/method.md §7 steps 2-3: (forward speed goal, turn rate goal) towards the target."""
    if not has_target:
        pid_reset(hpid)
        return 0.0, 0.0
    x = s[RS_X]
    y = s[RS_Y]
    dx = tx - x
    dy = ty - y
    dist = distance_cm(dx, dy)
    if dist < p.arrive_cm:
        pid_reset(hpid)
        return 0.0, 0.0
    e = (math.atan2(dy, dx) - s[RS_HEADING] + math.pi) % _TWO_PI - math.pi
    omega_goal = pid_update(hpid, e, p.dt_s)
    mt = p.max_turn_rad_s
    if omega_goal > mt:
        omega_goal = mt
    elif omega_goal < -mt:
        omega_goal = -mt
    if e > p.rotate_first_rad or e < -p.rotate_first_rad:
        return 0.0, omega_goal  # rotate on the spot first
    # stopping ramp: the speed at which a constant deceleration stops at the target (linear in time),
    # allowing for the motor lag
    room = dist - p.arrive_cm - s[RS_SPEED] * p.lag_s
    v_stop = math.sqrt(p.two_decel_cm_s2 * room) if room > 0.0 else 0.0
    return (cap if cap < v_stop else v_stop) * math.cos(e), omega_goal


@rule
def robot_step(p: RobotParams, s, hpid, spid, has_target: bool, tx: float, ty: float, cap: float) -> None:
    """docs/method.md §7 steps 2-7, one control step: advances the state ``s`` (layout RS_*) and the heading
    and speed PIDs (layout PID_*) towards the target (tx, ty) (already clamped) at most at ``cap`` cm/s."""
    dt = p.dt_s
    v_goal, omega_goal = _goals(p, s, hpid, has_target, tx, ty, cap)
    # linear ramps of the speed reference
    ref = s[RS_SPEED_REF]
    if v_goal > ref:  # min(v_goal, ref + accel) and max(v_goal, ref - decel), written out
        ref += p.accel_step_cm_s
        if not ref < v_goal:
            ref = v_goal
    else:
        ref -= p.decel_step_cm_s
        if not ref > v_goal:
            ref = v_goal
    if ref > cap:
        ref = cap
    s[RS_SPEED_REF] = ref
    # speed PID: feed-forward + correction; forward only, never above the cap
    if ref > 0.0:
        u = ref + pid_update(spid, ref - s[RS_SPEED], dt)
        if u > cap:
            u = cap
        elif u < 0.0:
            u = 0.0
    else:
        u = 0.0
        pid_reset(spid)
    vl_cmd, vr_cmd = wheel_speeds(u, omega_goal, p.wheel_distance_cm, p.top_wheel_cm_s)
    a = p.motor_alpha
    vl = s[RS_V_LEFT] + (vl_cmd - s[RS_V_LEFT]) * a
    vr = s[RS_V_RIGHT] + (vr_cmd - s[RS_V_RIGHT]) * a
    v = 0.5 * (vl + vr)
    if v > cap:  # the cap is a hard limit: shift both wheels, keep the turn
        vl -= v - cap
        vr -= v - cap
        v = cap
    omega = (vr - vl) / p.wheel_distance_cm
    s[RS_V_LEFT] = vl
    s[RS_V_RIGHT] = vr
    s[RS_SPEED] = v
    s[RS_TURN_RATE] = omega
    h = s[RS_HEADING]
    hm = h + 0.5 * omega * dt
    x = s[RS_X] + v * math.cos(hm) * dt
    y = s[RS_Y] + v * math.sin(hm) * dt
    bx = p.body_x_cm
    by = p.body_y_cm
    s[RS_X] = bx if x > bx else (-bx if x < -bx else x)
    s[RS_Y] = by if y > by else (-by if y < -by else y)
    s[RS_HEADING] = (h + omega * dt + math.pi) % _TWO_PI - math.pi


def _state_property(i: int, doc: str) -> property:
    def get(self):
        return self.state[i]

    def put(self, value):
        self.state[i] = value

    return property(get, put, doc=doc)


class SimulatedRobot:
    """Differential-drive robot of docs/method.md §7; ``send`` like :class:`controller.robot.link.RobotLink`.

    Read the state from ``x_cm``, ``y_cm``, ``heading_rad``, ``speed_cm_s`` (forward), ``turn_rate_rad_s``,
    ``v_left_cm_s``, ``v_right_cm_s`` (views of ``state``, layout RS_*); ``target_cm`` is the clamped target
    in use (None: holding still). ``params`` (:class:`RobotParams`) are its parameters.
    """

    x_cm = _state_property(RS_X, "cm")
    y_cm = _state_property(RS_Y, "cm")
    heading_rad = _state_property(RS_HEADING, "rad")
    speed_cm_s = _state_property(RS_SPEED, "forward, cm/s")
    v_left_cm_s = _state_property(RS_V_LEFT, "cm/s")
    v_right_cm_s = _state_property(RS_V_RIGHT, "cm/s")
    speed_ref_cm_s = _state_property(RS_SPEED_REF, "cm/s")
    turn_rate_rad_s = _state_property(RS_TURN_RATE, "counter-clockwise, rad/s")

    def __init__(self, cfg: TanksideConfig, tank: Tank, x_cm: float, y_cm: float, heading_rad: float) -> None:
        rc = cfg.robot
        dt = cfg.dt_s
        self.dt_s = dt
        self._tank = tank
        self.params = p = robot_params(cfg, tank)
        self.heading_pid = PID(rc.heading_kp, rc.heading_ki, rc.heading_kd, dt, rc.heading_i_limit)
        self.speed_pid = PID(rc.speed_kp, rc.speed_ki, rc.speed_kd, dt, rc.speed_i_limit)
        self.body_length_cm = rc.body_length_cm
        self.state = [0.0] * ROBOT_STATE_SIZE
        bx, by = p.body_x_cm, p.body_y_cm
        x, y = float(x_cm), float(y_cm)
        self.x_cm = bx if x > bx else (-bx if x < -bx else x)
        self.y_cm = by if y > by else (-by if y < -by else y)
        self.heading_rad = (float(heading_rad) + math.pi) % _TWO_PI - math.pi
        self.target_cm: tuple[float, float] | None = None
        self.speed_cap_cm_s = 0.0

    # -- commands ------------------------------------------------------------------------------------
    def send(self, target_cm: tuple[float, float] | None, speed_cap_cm_s: float) -> None:
        """Next target (clamped inside the walls; None: hold still) and this step's speed cap (cm/s)."""
        p = self.params
        self.target_cm = None if target_cm is None else clamp_target(p, target_cm[0], target_cm[1])
        self.speed_cap_cm_s = clamp_cap(p, float(speed_cap_cm_s))

    def close(self) -> None:
        self.target_cm = None

    def pose(self) -> Pose:
        return Pose(self.x_cm, self.y_cm, self.heading_rad)

    # -- one control step ----------------------------------------------------------------------------
    def step(self) -> None:
        target = self.target_cm
        if target is None:
            robot_step(self.params, self.state, self.heading_pid.state, self.speed_pid.state, False, 0.0, 0.0,
                       self.speed_cap_cm_s)
        else:
            robot_step(self.params, self.state, self.heading_pid.state, self.speed_pid.state, True, target[0],
                       target[1], self.speed_cap_cm_s)
