"""The behaviour's state machine: milling, approach and lead (docs/method.md §2, §5, §6), driven by the scores
(docs/method.md §3) and the mode's carefulness policy (docs/method.md §4).

    MILLING --start_trial--> APPROACH --fish within 12 cm for > 2 s, not closer than 6 cm--> LEAD
    LEAD --fish beyond 28 cm for > 1 s--> APPROACH;   APPROACH / LEAD --stop--> STOPPED

Every phase change is an Event(t_s, "phase", "<from> -> <to>: <reason>"). The random mode adds an Event
of type "carefulness" for each bin it draws.

One trial step (:meth:`Behaviour.step`): the scores advance with the current positions (docs/method.md §3,
``ScoreState``), the carefulness policy takes the new avoidance score (docs/method.md §4,
``policy.update``), then the current phase's method runs: :meth:`Behaviour._approach` or
:meth:`Behaviour._lead`. Each checks its transition first; after a change the new phase's target is the
step's target. Targets and speed caps come from the pure functions of approach.py (docs/method.md §5) and
lead.py (docs/method.md §6) and are clamped ``cfg.robot.target_margin_cm`` inside the walls.

A lost fish or robot (None, or NaN coordinates) holds the robot still (target None); scores, carefulness
and timers do not advance. Timers count valid steps times dt.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from controller.behaviour.approach import approach_speed_cap_cm_s, approach_target, approach_transition
from controller.behaviour.carefulness import MODES, RandomCarefulness, make_policy
from controller.behaviour.lead import LeadState, lead_speed_cap_cm_s, lead_transition
from controller.behaviour.milling import milling_lookahead_rad, milling_target
from controller.config import TanksideConfig
from controller.geometry import Tank, milling_centre
from controller.metrics import ScoreState
from controller.trial_log import Event, Phase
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
    values after this step (docs/method.md §3, §4); ``events`` are the phase changes (and draws) of this step."""

    phase: Phase
    target_cm: tuple[float, float] | None
    speed_cap_cm_s: float
    carefulness: float
    avoidance_score: float
    follow_score: float
    events: list[Event] = field(default_factory=list)


class BehaviourParams(NamedTuple):
    """The behaviour's parameters as derived from the configuration and the tank (Behaviour.params; what the
    compiled engine takes, under the same names in its TrialParams): the target limits ``lx``, ``ly`` (cm),
    the milling circle (centre, radius cm, look-ahead rad, speed cm/s, docs/method.md §2), the approach's
    target distance (cm), maximum turn (rad), speed (v_max, base, normaliser) and transitions (comfort,
    too close cm, lead after s, docs/method.md §5), the lead's waiting distance (cm), losing time (s), speed
    cap (cm/s) and bursts (cm, docs/method.md §6)."""

    lx: float
    ly: float
    mill_cx: float
    mill_cy: float
    mill_r: float
    mill_ahead: float
    mill_cap: float
    target_d: float
    max_turn: float
    v_max: float
    speed_base: float
    speed_norm: float
    comfort: float
    too_close: float
    lead_after: float
    wait_within: float
    lose_after: float
    lead_cap: float
    burst_cm: float
    burst_done_cm: float
    first_away: float


class Behaviour:
    """One trial's behaviour in one of MODES ("competent", "fixed", "random", "inverse")."""

    def __init__(self, cfg: TanksideConfig, mode: str, rng: np.random.Generator, tank: Tank):
        if mode not in MODES:
            raise ValueError(f"unknown mode {mode!r}; choose one of {', '.join(MODES)}")
        self.mode = mode
        self.tank = tank
        dt = float(cfg.dt_s)
        self.dt_s = dt
        self.scores = ScoreState(cfg.metrics, dt)  # docs/method.md §3
        self.policy = make_policy(mode, cfg.carefulness, dt, rng, cfg.protocol.trial_duration_s)  # §4
        self._announce_draws = isinstance(self.policy, RandomCarefulness)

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

        # docs/method.md §6 lead
        ld = cfg.lead
        self.lead = LeadState(tank.corner_targets(ld.corner_inset_cm), ld.burst_cm, ld.wait_within_cm,
                              ld.burst_done_cm, (self._lx, self._ly), ld.first_corner_away)
        self._wait_within = float(ld.wait_within_cm)
        self._lose_after = float(ld.lose_after_s)
        self._lead_cap = lead_speed_cap_cm_s(self._v_max, float(ld.speed_factor), self._speed_norm)

        self.phase = Phase.MILLING
        self._pending: list[Event] = []
        self._milling_announced = False
        self._near_steps = 0  # consecutive valid approach steps with the fish within comfort_cm
        self._far_steps = 0  # consecutive valid lead steps with the fish beyond wait_within_cm
        self._cap = self._mill_cap
        self.approach_count = 0

    def params(self) -> BehaviourParams:
        """This behaviour's parameters as one typed record (what the compiled engine takes)."""
        return BehaviourParams(
            lx=self._lx, ly=self._ly, mill_cx=self._mill_cx, mill_cy=self._mill_cy, mill_r=self._mill_r,
            mill_ahead=self._mill_ahead, mill_cap=self._mill_cap, target_d=self._target_d, max_turn=self._max_turn,
            v_max=self._v_max, speed_base=self._speed_base, speed_norm=self._speed_norm, comfort=self._comfort,
            too_close=self._too_close, lead_after=self._lead_after, wait_within=self._wait_within,
            lose_after=self._lose_after, lead_cap=self._lead_cap, burst_cm=self.lead.burst_cm,
            burst_done_cm=self.lead.done_cm, first_away=1.0 if self.lead.first_away else 0.0)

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
        events = self._take_events()
        if robot is None:
            return self._hold(_MILLING, self._mill_cap, events)
        x, y = milling_target(robot.x_cm, robot.y_cm, self._mill_cx, self._mill_cy, self._mill_r, self._mill_ahead)
        return self._decide(_MILLING, x, y, self._mill_cap, events)

    def start_trial(self, t_s: float) -> None:
        """Scores and carefulness to their initial values, phase APPROACH. Its events come with the next
        Decision (``step`` at the same t_s)."""
        self.scores.reset()
        self.policy.reset()
        self.lead.corners_visited.clear()
        self.approach_count = 0
        self._far_steps = 0
        self._enter_approach(t_s, "trial started")

    def stop(self, t_s: float, reason: str = "trial ended") -> Decision:
        """Phase STOPPED, target None (the robot holds still)."""
        if self.phase is not _STOPPED:
            if self.phase is _APPROACH:
                self.policy.end_approach(t_s)
            self._change(t_s, Phase.STOPPED, reason)
        return self._hold(_STOPPED, 0.0, self._take_events())

    def step(self, fish: Pose | None, robot: Pose | None, t_s: float) -> Decision:
        """One trial step (docs/method.md §3-§6). ``fish`` is the fish the robot works with."""
        phase = self.phase
        if phase is not _APPROACH and phase is not _LEAD:
            raise RuntimeError(f"Behaviour.step in phase {_NAMES[phase]}: call start_trial first")
        events = self._pending
        if events:
            self._pending = []
        else:
            events = []
        sc = self.scores
        if fish is None or robot is None:
            sc.mark_lost()
            return self._hold(phase, self._cap, events)
        sc.update(fish.x_cm, fish.y_cm, robot.x_cm, robot.y_cm)  # docs/method.md §3
        dist = sc.distance_cm
        if dist != dist:  # NaN coordinates: lost like None (ScoreState has marked it)
            return self._hold(phase, self._cap, events)
        if sc.updated:
            self.policy.update(sc.avoidance)  # docs/method.md §4 (fixed and random keep their value)
        if phase is _APPROACH:
            return self._approach(fish, robot, dist, t_s, events)
        return self._lead(fish, robot, dist, t_s, events)

    # -- the phases ------------------------------------------------------------------------------------
    def _approach(self, fish: Pose, robot: Pose, dist: float, t_s: float, events: list[Event]) -> Decision:
        """docs/method.md §5. Transition: the fish within ``comfort_cm`` (12 cm) for more than ``lead_after_s``
        (2 s) of consecutive steps and not closer than ``too_close_cm`` (6 cm) -> LEAD. Otherwise the target
        rotated by the carefulness, at the carefulness's speed cap."""
        self._near_steps, go = approach_transition(self._near_steps, dist, self._comfort, self._too_close,
                                                   self._lead_after, self.dt_s)
        if go:
            near_s = self._near_steps * self.dt_s
            self._enter_lead(t_s, f"fish within {self._comfort:.1f} cm for {near_s:.2f} s", fish, robot, events)
            return self._lead_decision(robot, dist, events)
        return self._approach_decision(fish, robot, events)

    def _lead(self, fish: Pose, robot: Pose, dist: float, t_s: float, events: list[Event]) -> Decision:
        """docs/method.md §6. Transition: the fish beyond ``wait_within_cm`` (28 cm) for more than
        ``lose_after_s`` (1 s) of consecutive steps -> APPROACH. Otherwise the next burst towards the corners,
        clockwise, waiting for the fish before each burst."""
        self._far_steps, go = lead_transition(self._far_steps, dist, self._wait_within, self._lose_after, self.dt_s)
        if go:
            far_s = self._far_steps * self.dt_s
            self._enter_approach(t_s, f"fish beyond {self._wait_within:.1f} cm for {far_s:.2f} s", events)
            return self._approach_decision(fish, robot, events)
        return self._lead_decision(robot, dist, events)

    def _approach_decision(self, fish: Pose, robot: Pose, events: list[Event]) -> Decision:
        """docs/method.md §5: target and speed cap for the current carefulness."""
        a = self.policy.value
        h = fish.heading_rad
        if h != h:  # heading unknown (NaN): take +x, so the target stays finite
            h = 0.0
        x, y = approach_target(fish.x_cm, fish.y_cm, h, robot.x_cm, robot.y_cm, a, self._target_d, self._max_turn)
        self._cap = cap = approach_speed_cap_cm_s(a, self._v_max, self._speed_base, self._speed_norm)
        sc = self.scores
        return Decision(_APPROACH, self._clamped(x, y), cap, a, sc.avoidance, sc.follow, events)

    def _lead_decision(self, robot: Pose, dist: float, events: list[Event]) -> Decision:
        """docs/method.md §6: the current burst's target (LeadState), at the lead speed cap."""
        x, y = self.lead.target(robot.x_cm, robot.y_cm, dist)
        self._cap = cap = self._lead_cap
        sc = self.scores
        return Decision(_LEAD, self._clamped(x, y), cap, self.policy.value, sc.avoidance,
                        sc.follow, events)

    # -- transitions -----------------------------------------------------------------------------------
    def _enter_approach(self, t_s: float, reason: str, events: list[Event] | None = None) -> None:
        """Phase APPROACH; the policy begins an approach (random draws its bin, docs/method.md §4)."""
        self._change(t_s, Phase.APPROACH, reason, events)
        self.approach_count += 1
        self._near_steps = 0
        pol = self.policy
        pol.begin_approach(t_s)
        if self._announce_draws:
            text = f"approach {self.approach_count}: bin {pol.bin} drawn, carefulness {pol.value:.2f}"
            (self._pending if events is None else events).append(Event(t_s, "carefulness", text))
        self._cap = approach_speed_cap_cm_s(pol.value, self._v_max, self._speed_base, self._speed_norm)

    def _enter_lead(self, t_s: float, reason: str, fish: Pose, robot: Pose, events: list[Event]) -> None:
        """Phase LEAD; the policy ends its approach (random corrects chi, docs/method.md §4); the first corner
        is chosen from the robot's position (docs/method.md §6)."""
        self.policy.end_approach(t_s)
        self._change(t_s, Phase.LEAD, reason, events)
        self._far_steps = 0
        self.lead.begin(robot.x_cm, robot.y_cm, fish.x_cm, fish.y_cm)

    def _change(self, t_s: float, new: Phase, reason: str, events: list[Event] | None = None) -> None:
        """The phase change and its event: into ``events`` (this step's) or, between steps, the pending ones."""
        ev = Event(t_s, "phase", f"{_NAMES[self.phase]} -> {_NAMES[new]}: {reason}")
        (self._pending if events is None else events).append(ev)
        self.phase = new

    # -- decisions -------------------------------------------------------------------------------------
    def _take_events(self) -> list[Event]:
        events = self._pending
        if events:
            self._pending = []
            return events
        return []

    def _decide(self, phase: Phase, x: float, y: float, cap: float, events: list[Event]) -> Decision:
        """The Decision with the target clamped ``target_margin_cm`` inside the walls."""
        sc = self.scores
        return Decision(phase, self._clamped(x, y), cap, self.policy.value, sc.avoidance, sc.follow, events)

    def _clamped(self, x: float, y: float) -> tuple[float, float]:
        """The target clamped ``target_margin_cm`` inside the walls: (min(max(x, -lx), lx), min(max(y, -ly),
        ly)) written out (to the bit, NaN kept; builtin min and max cost most of a step's decision)."""
        lx = self._lx
        ly = self._ly
        x = -lx if x < -lx else x
        y = -ly if y < -ly else y
        return (lx if x > lx else x, ly if y > ly else y)

    def _hold(self, phase: Phase, cap: float, events: list[Event]) -> Decision:
        """A Decision with no target: the robot holds still."""
        sc = self.scores
        return Decision(phase, None, cap, self.policy.value, sc.avoidance, sc.follow, events)
