"""What one control step records: the row that goes to the track file, the telemetry hub and the panel.

Phase and stage codes are stored per step in the track file as small integers; their names are stored
with them (attribute ``values``), so the file explains itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, StrEnum

from controller.world import Pose


class Phase(IntEnum):
    """docs/method.md §2, 5, 6: what the robot is doing."""

    MILLING = 0
    APPROACH = 1
    LEAD = 2
    STOPPED = 3
    OTHER = 4  # a plug-in leader's own label (controller/leaders.py; the label itself is in the phase events)


class Stage(IntEnum):
    """docs/method.md §2: where the trial is in its timeline."""

    ACCLIMATISATION = 0  # fish in the closed box, robot milling
    EMERGENCE = 1  # door open, robot milling until the fish has left the box
    TRIAL = 2  # the trial clock runs and the mode's behaviour acts
    ENDED = 3


PHASE_NAMES = [p.name.lower() for p in Phase]
STAGE_NAMES = [s.name.lower() for s in Stage]


class EndReason(StrEnum):
    """Why a trial ended (docs/method.md §2): the whole trial duration ran, it was stopped early (by the
    experimenter, or because the fish did not emerge) with its data kept, aborted (does not count), or
    the controller failed."""

    COMPLETED = "completed"
    STOPPED = "stopped"
    ABORTED = "aborted"
    FAILED = "failed"


@dataclass(slots=True)
class Event:
    """A pyControl-style log row: time, type, content, and the typed fields that say what it means.

    ``text`` is for people; programs read the fields (nothing is parsed out of the text):
    ``stage``: stage events, the stage entered (a name of STAGE_NAMES); ``end_reason``: the stage event
    that ends the trial, why (an :class:`EndReason` value); ``prompt_kind``: prompt and ack events, the
    prompt's kind (controller.experimenter.PROMPTS)."""

    t_s: float
    type: str  # e.g. "phase", "stage", "prompt", "ack", "note", "tracking"
    text: str
    prompt_kind: str | None = None
    stage: str | None = None
    end_reason: str | None = None

    def as_dict(self) -> dict:
        return {"t_s": round(self.t_s, 4), "type": self.type, "text": self.text, "stage": self.stage,
                "end_reason": self.end_reason, "prompt_kind": self.prompt_kind}


@dataclass(slots=True)
class StepRow:
    """One control step. Times in s since the fish was placed in the box (the file's first sample)."""

    step: int
    t_s: float
    stage: Stage
    phase: Phase
    fish: list[Pose | None]
    robot: Pose | None
    target_cm: tuple[float, float] | None
    carefulness: float
    avoidance_score: float
    follow_score: float
    quality: float = 1.0
    truth_fish: list[Pose] | None = None
    truth_robot: Pose | None = None
    trial_time_s: float | None = None  # since the trial clock started (None before)
