"""The behaviour's explicit state machine (docs/method.md §2, 5, 6) and the mode's carefulness policy (docs/method.md §4).

    MILLING --start_trial--> APPROACH --fish within 12 cm for > 2 s, not closer than 6 cm--> LEAD
    LEAD --fish beyond 28 cm for > 1 s--> APPROACH;   APPROACH / LEAD --stop--> STOPPED

Every phase change is an Event(t_s, "phase", "<from> -> <to>: <reason>"). The random mode adds an Event
of type "carefulness" for each bin it draws.

Per trial step: the scores (docs/method.md §3) advance with the current positions, the carefulness policy integrates
(competent, inverse), the phase rules run, then the target of the (new) phase is computed and clamped
``cfg.robot.target_margin_cm`` inside the walls. A lost fish or robot (None) holds the robot still
(target None); scores, carefulness and timers do not advance. Timers count valid steps times dt.

Plain floats only in the step path; configuration values are copied into attributes here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from controller.behaviour.carefulness import MODES, AdaptiveCarefulness, RandomCarefulness, make_policy
from controller.behaviour.lead import LeadState
from controller.behaviour.milling import milling_lookahead_rad, milling_target
from controller.config import TanksideConfig
from controller.geometry import Tank, milling_centre
from controller.metrics import ScoreState
from controller.record import Event, Phase
from controller.world import Pose

_NAMES = {p: p.name.lower() for p in Phase}
# Module-level members compared with ``is`` in the step path (IntEnum ``==`` costs ~0.25 us per comparison).
_MILLING = Phase.MILLING
_APPROACH = Phase.APPROACH
_LEAD = Phase.LEAD
_STOPPED = Phase.STOPPED


@dataclass(slots=True)
class Decision:
    """What the behaviour wants this step. ``target_cm`` None: hold still. Scores and carefulness are the
    values after this step (docs/method.md §3, 4); ``events`` are the phase changes (and draws) of this step."""

    phase: Phase
    target_cm: tuple[float, float] | None
    speed_cap_cm_s: float
    carefulness: float
    avoidance_score: float
    follow_score: float
    events: list[Event] = field(default_factory=list)


class Behaviour:
    """One trial's behaviour in one of MODES ("competent", "fixed", "random", "inverse")."""

    def __init__(self, cfg: TanksideConfig, mode: str, rng: np.random.Generator, tank: Tank):
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        self.mode = mode
        self.tank = tank
        dt = float(cfg.dt_s)
        self.dt_s = dt
        self.scores = ScoreState(cfg.metrics, dt)
        self.policy = make_policy(mode, cfg.carefulness, dt, rng, cfg.protocol.trial_duration_s)
        self._adaptive = isinstance(self.policy, AdaptiveCarefulness)
        c = cfg.carefulness
        self._printed = c.form == "printed"
        self._eta = float(c.eta)
        self._base = float(c.baseline)
        self._sign = -1.0 if mode == "inverse" else 1.0
        self._random = isinstance(self.policy, RandomCarefulness)

        margin = float(cfg.robot.target_margin_cm)
        self._lx = tank.half_width_cm - margin
        self._ly = tank.half_height_cm - margin

        # docs/method.md §2 milling
        p = cfg.protocol
        self._mill_cx, self._mill_cy = milling_centre(tank, p)
        self._mill_r = p.milling_diameter_cm / 2.0
        self._mill_ahead = milling_lookahead_rad(p.milling_speed_cm_s, p.milling_lookahead_s, self._mill_r)
        self._mill_cap = float(p.milling_speed_cm_s)

        # docs/method.md §5 approach
        a = cfg.approach
        self._target_d = float(a.target_distance_cm)
        self._max_turn = float(a.max_turn_rad)
        self._v_max = float(a.v_max_cm_s)
        self._speed_base = float(a.speed_base)
        self._speed_norm = float(a.speed_normaliser)
        self._comfort = float(a.comfort_cm)
        self._too_close = float(a.too_close_cm)
        self._lead_after = float(a.lead_after_s)
        self._turn_a = math.nan  # cache of cos/sin(a * max_turn)
        self._turn_c = 1.0
        self._turn_s = 0.0

        # docs/method.md §6 lead
        ld = cfg.lead
        self.lead = LeadState(tank.corner_targets(ld.corner_inset_cm), ld.burst_cm, ld.wait_within_cm,
                              ld.burst_done_cm, (self._lx, self._ly))
        self._wait_within = float(ld.wait_within_cm)
        self._lose_after = float(ld.lose_after_s)
        self._lead_cap = self._v_max * float(ld.speed_factor) / self._speed_norm

        self.phase = Phase.MILLING
        self._pending: list[Event] = []
        self._milling_announced = False
        self._near_steps = 0  # consecutive valid approach steps with the fish within comfort_cm
        self._far_steps = 0  # consecutive valid lead steps with the fish beyond wait_within_cm
        self._cap = self._mill_cap
        self.approach_count = 0

    # -- helpers ---------------------------------------------------------------------------------------
    def _change(self, t_s: float, new: Phase, reason: str) -> None:
        self._pending.append(Event(t_s, "phase", f"{_NAMES[self.phase]} -> {_NAMES[new]}: {reason}"))
        self.phase = new

    def _begin_approach(self, t_s: float) -> None:
        self.approach_count += 1
        self._near_steps = 0
        self.policy.begin_approach(t_s)
        if self._random:
            pol = self.policy
            self._pending.append(Event(t_s, "carefulness", f"approach {self.approach_count}: bin {pol.bin} drawn, "
                                                           f"carefulness {pol.value:.2f}"))

    def approach_cap_cm_s(self, carefulness: float) -> float:
        """docs/method.md §5: v_max * (1 - a + s_c) / 1.2."""
        return self._v_max * (1.0 - carefulness + self._speed_base) / self._speed_norm

    # -- the contract ----------------------------------------------------------------------------------
    def mill(self, robot: Pose | None, t_s: float) -> Decision:
        """docs/method.md §2: phase MILLING, the target a little ahead on the milling circle (None if the robot is lost)."""
        if not self._milling_announced or self.phase is not _MILLING:
            reason = (f"circling {2 * self._mill_r:.0f} cm diameter at {self._mill_cap:.0f} cm/s around "
                      f"({self._mill_cx:.1f}, {self._mill_cy:.1f}) in front of the door")
            self._pending.append(Event(t_s, "phase", f"{_NAMES[self.phase] if self._milling_announced else 'start'}"
                                                     f" -> milling: {reason}"))
            self.phase = Phase.MILLING
            self._milling_announced = True
        events = self._pending
        self._pending = []
        sc = self.scores
        if robot is None:
            target = None
        else:
            x, y = milling_target(robot.x_cm, robot.y_cm, self._mill_cx, self._mill_cy, self._mill_r, self._mill_ahead)
            lx, ly = self._lx, self._ly
            target = (min(max(x, -lx), lx), min(max(y, -ly), ly))
        return Decision(Phase.MILLING, target, self._mill_cap, self.policy.value, sc.avoidance, sc.follow, events)

    def start_trial(self, t_s: float) -> None:
        """Scores and carefulness to their initial values, phase APPROACH. Its events come with the next
        Decision (``step`` at the same t_s)."""
        self.scores.reset()
        self.policy.reset()
        self.lead.corners_visited.clear()
        self.approach_count = 0
        self._far_steps = 0
        self._change(t_s, Phase.APPROACH, "trial started")
        self._begin_approach(t_s)
        self._cap = self.approach_cap_cm_s(self.policy.value)

    def stop(self, t_s: float, reason: str = "trial ended") -> Decision:
        """Phase STOPPED, target None (the robot holds still)."""
        if self.phase is not _STOPPED:
            if self.phase is _APPROACH:
                self.policy.end_approach(t_s)
            self._change(t_s, Phase.STOPPED, reason)
        events = self._pending
        self._pending = []
        sc = self.scores
        return Decision(Phase.STOPPED, None, 0.0, self.policy.value, sc.avoidance, sc.follow, events)

    def step(self, fish: Pose | None, robot: Pose | None, t_s: float) -> Decision:
        """One trial step (docs/method.md §3-6). ``fish`` is the fish the robot works with."""
        phase = self.phase
        if phase is not _APPROACH and phase is not _LEAD:
            raise RuntimeError(f"Behaviour.step in phase {_NAMES[phase]}: call start_trial first")
        events = self._pending
        if events:
            self._pending = []
        else:
            events = []
        sc = self.scores
        policy = self.policy
        dt = self.dt_s
        if fish is None or robot is None:
            sc.mark_lost()
            return Decision(phase, None, self._cap, policy.value, sc.avoidance, sc.follow, events)

        fx = fish.x_cm
        fy = fish.y_cm
        rx = robot.x_cm
        ry = robot.y_cm
        sc.update(fx, fy, rx, ry)
        dist = sc.distance_cm
        if dist != dist:  # NaN coordinates: lost like None (ScoreState has marked it)
            return Decision(phase, None, self._cap, policy.value, sc.avoidance, sc.follow, events)
        if self._adaptive and sc.updated:
            # policy.update inlined: carefulness_integrator / carefulness_printed (docs/method.md §4), same float ops
            if self._printed:
                a = (1.0 - self._eta) * policy.value + self._eta * (self._sign * (sc.avoidance - self._base)) * dt
            else:
                a = policy.value + self._eta * (self._sign * (sc.avoidance - self._base)) * dt
            if a < 0.0:
                a = 0.0
            elif a > 1.0:
                a = 1.0
            policy.value = a
        else:
            a = policy.value

        if phase is _APPROACH:
            if dist <= self._comfort:
                self._near_steps += 1
                near_s = self._near_steps * dt
                if near_s > self._lead_after and dist >= self._too_close:
                    policy.end_approach(t_s)
                    self._change(t_s, Phase.LEAD, f"fish within {self._comfort:.1f} cm for {near_s:.2f} s")
                    events.extend(self._pending)
                    self._pending = []
                    self._far_steps = 0
                    self.lead.begin(rx, ry)
                    phase = _LEAD
            else:
                self._near_steps = 0
        else:
            if dist > self._wait_within:
                self._far_steps += 1
                far_s = self._far_steps * dt
                if far_s > self._lose_after:
                    self._change(t_s, Phase.APPROACH, f"fish beyond {self._wait_within:.1f} cm for {far_s:.2f} s")
                    self._begin_approach(t_s)
                    events.extend(self._pending)
                    self._pending = []
                    a = policy.value
                    phase = _APPROACH
            else:
                self._far_steps = 0

        if phase is _APPROACH:
            # approach_target (docs/method.md §5) inlined, with cos/sin of a * pi/2 cached while a is unchanged
            vx = rx - fx
            vy = ry - fy
            h = fish.heading_rad
            if h != h:  # heading unknown (NaN): take +x, so the target stays finite
                h = 0.0
            ch = math.cos(h)
            sh = math.sin(h)
            n = math.sqrt(vx * vx + vy * vy)
            if n > 0.0:
                ux = vx / n
                uy = vy / n
            else:
                ux = ch
                uy = sh
            if a != self._turn_a:
                self._turn_a = a
                nu = a * self._max_turn
                self._turn_c = math.cos(nu)
                self._turn_s = math.sin(nu)
            c = self._turn_c
            si = self._turn_s if ch * vy - sh * vx > 0.0 else -self._turn_s  # s = +1 robot left of the fish
            td = self._target_d
            px = fx + td * ux - rx
            py = fy + td * uy - ry
            x = rx + c * px - si * py
            y = ry + si * px + c * py
            cap = self._v_max * (1.0 - a + self._speed_base) / self._speed_norm
        else:
            x, y = self.lead.target(rx, ry, dist)
            cap = self._lead_cap
        lx = self._lx
        ly = self._ly
        self._cap = cap
        return Decision(phase, (min(max(x, -lx), lx), min(max(y, -ly), ly)), cap, a, sc.avoidance, sc.follow, events)
