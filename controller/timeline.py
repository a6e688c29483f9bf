"""The trial's timeline (docs/method.md §2) as a state machine, one method per stage:

    acclimatisation: fish in the closed box, robot milling; at ``acclimatisation_s`` prompt ``door_opened``
    emergence: the door is open, milling; prompts ``lid_removed`` ``lid_after_s`` after the door and
               ``box_removed`` ``box_after_s`` after the lid prompt; the trial clock starts when the fish
               has left the box with its whole body, or the trial stops after ``max_emergence_s``
    trial:     the mode's behaviour; at ``trial_duration_s`` the trial is complete
    ended

The experimenter (controller/experimenter.py) is prompted and acknowledges; an acknowledgement acts on
the world (door, lid, box). What the timeline decides for the trial, it returns from :meth:`advance`;
what it records, it hands to ``record`` (the trial's events). The compiled engine runs the same rules on
arrays (controller/sim/engine/timeline.py) with this module's :class:`TimelineParams`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from controller.experimenter import Experimenter
from controller.geometry import Tank
from controller.trial_log import Stage
from controller.world import Observation, Pose, World


class TimelineParams(NamedTuple):
    """The timeline's parameters (what the compiled engine takes, under the same names in its TrialParams):
    acclimatisation, lid and box prompts, the longest emergence and the simulated experimenter's reaction
    (s), the fish's body length (cm, the start box's emergence test), the trial's duration (s)."""

    acclimatisation_s: float
    lid_after_s: float
    box_after_s: float
    max_emergence_s: float
    reaction_s: float
    body_length_cm: float
    trial_duration_s: float

    @classmethod
    def from_protocol(cls, protocol, reaction_s: float = 0.0) -> TimelineParams:
        """From the configuration's [protocol]; ``reaction_s``: the simulated experimenter's (0 for a person)."""
        return cls(acclimatisation_s=float(protocol.acclimatisation_s), lid_after_s=float(protocol.lid_prompt_after_s),
                   box_after_s=float(protocol.box_prompt_after_s), max_emergence_s=float(protocol.max_emergence_s),
                   reaction_s=float(reaction_s), body_length_cm=float(protocol.fish_body_length_cm),
                   trial_duration_s=float(protocol.trial_duration_s))


class TimelineStep(NamedTuple):
    """What one step of the timeline decided: the trial clock started (``trial_started``), the trial is
    complete (``completed``: the reason), or it must stop at the next step (``stop``: the reason)."""

    trial_started: bool = False
    completed: str | None = None
    stop: str | None = None


NOTHING = TimelineStep()


def fish_has_left_box(tank: Tank, fish: Pose, body_length_cm: float) -> bool:
    """docs/method.md §2: the whole body (body_length_cm) is outside the start-box triangle.

    Conservative for any heading: the body's centre lies at least half a body length beyond the
    hypotenuse (box_depth is the signed distance from it, positive inside).
    """
    return tank.box_depth(fish.x_cm, fish.y_cm) <= -0.5 * body_length_cm


Record = Callable[..., None]  # record(t_s, type, text, *, prompt_kind=None, stage=None): the trial's event


class Timeline:
    """One trial's timeline. ``start_box=False``: no box and no prompts, the trial clock runs from 0."""

    def __init__(self, params: TimelineParams, tank: Tank, world: World, experimenter: Experimenter,
                 record: Record, *, start_box: bool = True) -> None:
        self.params = params
        self.tank = tank
        self.world = world
        self.experimenter = experimenter
        self.record = record
        self.pending_prompts: list[str] = []
        self.prompted: set[str] = set()
        self.door_open_t: float | None = None
        self.lid_prompt_t: float | None = None
        self.trial_start_t: float | None = None
        if start_box:
            self.stage = Stage.ACCLIMATISATION
            world.set_door_open(False)
        else:
            self.stage = Stage.TRIAL
            self.trial_start_t = 0.0

    def advance(self, obs: Observation, t: float) -> TimelineStep:
        """The timeline at time t: the acknowledgements that have arrived, then the stage's rules."""
        for kind in self.experimenter.poll(t):
            self._acknowledged(kind, t)
        if self.stage == Stage.ACCLIMATISATION:
            return self.acclimatisation(t)
        if self.stage == Stage.EMERGENCE:
            return self.emergence(obs, t)
        if self.stage == Stage.TRIAL:
            return self.trial(t)
        return NOTHING

    def acclimatisation(self, t: float) -> TimelineStep:
        if t >= self.params.acclimatisation_s and "door_opened" not in self.prompted:
            self._prompt("door_opened", t)
        return NOTHING

    def emergence(self, obs: Observation, t: float) -> TimelineStep:
        p = self.params
        since_door = t - self.door_open_t
        if since_door >= p.lid_after_s and "lid_removed" not in self.prompted:
            self.lid_prompt_t = t
            self._prompt("lid_removed", t)
        if (self.lid_prompt_t is not None and t - self.lid_prompt_t >= p.box_after_s
                and "box_removed" not in self.prompted):
            self._prompt("box_removed", t)
        fish = obs.fish[0] if obs.fish else None
        if fish is not None and fish_has_left_box(self.tank, fish, p.body_length_cm):
            self.stage = Stage.TRIAL
            self.trial_start_t = t
            self.record(t, "stage", f"trial: the fish left the start box {since_door:.2f} s after the door opened",
                        stage=Stage.TRIAL)
            return TimelineStep(trial_started=True)
        if since_door >= p.max_emergence_s:
            return TimelineStep(stop=f"the fish did not leave the start box within {p.max_emergence_s:.0f} s")
        return NOTHING

    def trial(self, t: float) -> TimelineStep:
        if t - self.trial_start_t >= self.params.trial_duration_s - 1e-9:
            return TimelineStep(completed=f"trial duration {self.params.trial_duration_s:.0f} s reached")
        return NOTHING

    def next_prompt(self) -> tuple[str, float] | None:
        """The next timed prompt as (kind, due_at_s in track time), or None when none is timed: the door
        after the acclimatisation, the lid ``lid_after_s`` after the door opened, the box ``box_after_s``
        after the lid prompt (while the fish is in the box)."""
        p = self.params
        if self.stage == Stage.ACCLIMATISATION and "door_opened" not in self.prompted:
            return "door_opened", float(p.acclimatisation_s)
        if self.stage == Stage.EMERGENCE and self.door_open_t is not None:
            if "lid_removed" not in self.prompted:
                return "lid_removed", round(self.door_open_t + p.lid_after_s, 4)
            if self.lid_prompt_t is not None and "box_removed" not in self.prompted:
                return "box_removed", round(self.lid_prompt_t + p.box_after_s, 4)
        return None

    def _prompt(self, kind: str, t_s: float) -> None:
        self.prompted.add(kind)
        self.pending_prompts.append(kind)
        self.experimenter.prompt(kind, t_s)
        self.record(t_s, "prompt", kind, prompt_kind=kind)  # its words: experimenter.PROMPTS

    def _acknowledged(self, kind: str, t_s: float) -> None:
        if kind not in self.pending_prompts:
            self.record(t_s, "note", f"acknowledgement {kind} without a pending prompt ignored")
            return
        self.pending_prompts.remove(kind)
        self.record(t_s, "ack", kind, prompt_kind=kind)
        if kind == "door_opened":
            self.world.set_door_open(True)
            self.door_open_t = t_s
            self.stage = Stage.EMERGENCE
            self.record(t_s, "stage", "emergence: door open, milling until the fish has left the box",
                        stage=Stage.EMERGENCE)
        elif kind == "lid_removed":
            self.world.remove_lid()
        elif kind == "box_removed":
            self.world.remove_box()
