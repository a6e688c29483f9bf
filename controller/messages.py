"""The messages of a running trial: from its worker process to the service, and on to the browser.

A trial runs in its own process (server/tank/worker.py). What it reports crosses the pipe as one of the
types below (pickled), and the service's hub (server/live.py) sends each one's ``to_json()`` to every
browser on ``/ws/live``. The JSON shapes are documented once, in docs/api.md ("Live messages").

Worker -> service:

- :class:`Started` — the trial is built and runs (``camera``: it gives camera pictures); :class:`Error` — it
  could not be built (why, one line);
- :class:`Telemetry` — one control step (at most ``telemetry_hz`` per second of wall time);
- :class:`TracePoint` — one sample of the trial's trace (every ``TRACE_INTERVAL_S`` of trial time);
- :class:`EventMessage` — one row of the trial's event log (phase, stage, prompt, ack, note ...);
- :class:`Prompt` — a prompt fell due: the experimenter has something to do in the tank;
- :class:`NextPrompt` — the next timed prompt and when it falls due (whenever that changes);
- :class:`StepDurations` — compute times of the last control steps (for /api/health/steps);
- :class:`Finish` — the trial ended: why (:class:`EndReason`), its summary, the error if it failed.

- :class:`TankHealth` — robot link, end-to-end latency and tracking quality (twice a second);
- :class:`CameraFrame` — the camera's picture, scaled JPEG (a few per second).

Service -> worker: :class:`Stop`, :class:`Abort`, :class:`Acknowledge`, :class:`EmergencyStop`.

Service -> browser, besides the worker's messages above: :class:`Hello` (the first message of ``/ws/live``),
:class:`TrialChanged` (to the trial's tank's pages), and to every page of every tank :class:`TankPrompts`,
:class:`RecordChange` and :class:`BodySizeRecorded`.

Stages and phases travel by name (``controller.trial_log.STAGE_NAMES`` / ``PHASE_NAMES``), never by code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING

from controller.experimenter import PROMPTS
from controller.health import Latency, LinkState, TrackingState
from controller.trial_log import PHASE_NAMES, STAGE_NAMES, EndReason, StepRow
from controller.trial_log import Event as LogEvent

if TYPE_CHECKING:
    from controller.analysis.summary import TrialSummary
    from controller.tracks.writing import TrackStorageState
    from controller.video.recorder import VideoState

TRACE_INTERVAL_S = 0.2  # the trace of a trial: at most 5 Hz of trial time

__all__ = [
    "TRACE_FIELDS", "TRACE_INTERVAL_S", "Abort", "Acknowledge", "EndReason", "Error", "EventMessage", "Finish",
    "NextPrompt", "Prompt", "Started", "StepDurations", "Stop", "Telemetry", "TracePoint", "finite", "json_safe",
    "CameraFrame", "EmergencyStop", "PoseMessage", "TankHealth",
    "BodySizeRecorded", "Hello", "RecordChange", "TankPrompts", "TrialChanged",
]


def finite(x: float | None, ndigits: int = 4) -> float | None:
    """A JSON-safe number: NaN and infinities become None."""
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), ndigits)


def json_safe(v):
    """Summaries as JSON: numpy scalars and arrays to Python, NaN and infinities to None."""
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if hasattr(v, "tolist"):  # numpy scalar or array
        return json_safe(v.tolist())
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    return v


@dataclass(slots=True, frozen=True)
class PoseMessage:
    """A pose as the panel gets it: cm rounded to 0.001, rad to 0.0001 (docs/method.md §1)."""

    x_cm: float
    y_cm: float
    heading_rad: float

    @classmethod
    def of(cls, p) -> PoseMessage | None:
        """The rounded pose of a controller.world.Pose (None where not seen)."""
        if p is None:
            return None
        return cls(round(p.x_cm, 3), round(p.y_cm, 3), round(p.heading_rad, 4))

    def public(self) -> dict:
        return {"x_cm": self.x_cm, "y_cm": self.y_cm, "heading_rad": self.heading_rad}

    def __reduce__(self):
        return (PoseMessage, (self.x_cm, self.y_cm, self.heading_rad))


def _pose(p) -> PoseMessage | None:
    return PoseMessage.of(p)


def _public(p: PoseMessage | None) -> dict | None:
    return None if p is None else p.public()


def _xy(p) -> list | None:
    return None if p is None else [round(p.x_cm, 2), round(p.y_cm, 2)]


# -- worker -> service ------------------------------------------------------------------------------------
@dataclass(slots=True)
class Started:
    """The worker has built the trial and its control loop runs. ``camera``: the trial gives camera
    pictures (:class:`CameraFrame`): a real tank's camera or a simulated tank's rendered one, not a
    simulated tank tracked from its truth nor an outside tracker's poses."""

    camera: bool = False


@dataclass(slots=True)
class Error:
    """The trial could not be built (a camera that does not open ...): ``text`` says why."""

    text: str

    @property
    def line(self) -> str:
        """The message's last line (a traceback's last line is the exception)."""
        lines = self.text.strip().splitlines()
        return lines[-1] if lines else "unknown error"


@dataclass(slots=True)
class Telemetry:
    """One control step as the panel shows it. Positions in cm, headings in rad (docs/method.md §1)."""

    trial_id: int
    step: int
    t_s: float  # since the fish was placed in the box
    trial_time_s: float | None  # since the trial clock started (None before)
    stage: str  # a name of STAGE_NAMES
    phase: str  # a name of PHASE_NAMES
    mode: str
    fish: list[PoseMessage | None]  # per fish, None where not seen; JSON {x_cm, y_cm, heading_rad}
    robot: PoseMessage | None
    target_cm: list[float] | None
    carefulness: float | None
    avoidance_score: float | None
    follow_score: float | None
    quality: float | None

    @classmethod
    def from_step(cls, rec: StepRow, trial_id: int, mode: str) -> Telemetry:
        target = rec.target_cm
        return cls(
            trial_id, rec.step, round(rec.t_s, 4), finite(rec.trial_time_s), STAGE_NAMES[rec.stage],
            PHASE_NAMES[rec.phase], mode, [_pose(p) for p in rec.fish], _pose(rec.robot),
            None if target is None else [round(target[0], 3), round(target[1], 3)],
            finite(rec.carefulness), finite(rec.avoidance_score), finite(rec.follow_score), finite(rec.quality),
        )

    def __reduce__(self):  # pickled as the class and a tuple: the pipe's cost per message stays that of a tuple
        return (Telemetry, (self.trial_id, self.step, self.t_s, self.trial_time_s, self.stage, self.phase, self.mode,
                            self.fish, self.robot, self.target_cm, self.carefulness, self.avoidance_score,
                            self.follow_score, self.quality))

    def to_json(self) -> dict:
        return {
            "type": "telemetry", "trial_id": self.trial_id, "step": self.step, "t_s": self.t_s,
            "trial_time_s": self.trial_time_s, "stage": self.stage, "phase": self.phase, "mode": self.mode,
            "fish": [_public(p) for p in self.fish], "robot": _public(self.robot), "target_cm": self.target_cm, "carefulness": self.carefulness,
            "avoidance_score": self.avoidance_score, "follow_score": self.follow_score, "quality": self.quality,
        }


@dataclass(slots=True)
class TracePoint:
    """One sample of the trial's trace (the live page's charts and the trial page's plots)."""

    t_s: float | None
    trial_time_s: float | None
    stage: str
    phase: str
    carefulness: float | None
    avoidance_score: float | None
    follow_score: float | None
    fish_xy: list[float] | None  # [x_cm, y_cm] of the first fish, None where not seen
    robot_xy: list[float] | None

    @classmethod
    def from_step(cls, rec: StepRow) -> TracePoint:
        return cls(finite(rec.t_s), finite(rec.trial_time_s), STAGE_NAMES[rec.stage], PHASE_NAMES[rec.phase],
                   finite(rec.carefulness), finite(rec.avoidance_score), finite(rec.follow_score),
                   _xy(rec.fish[0] if rec.fish else None), _xy(rec.robot))

    def __reduce__(self):
        return (TracePoint, (self.t_s, self.trial_time_s, self.stage, self.phase, self.carefulness,
                             self.avoidance_score, self.follow_score, self.fish_xy, self.robot_xy))


# The trace's series, in TracePoint's order: a trace is {field: [value per sample]} (GET /api/live, .../trace).
TRACE_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(TracePoint))


@dataclass(slots=True)
class EventMessage:
    """One row of the trial's event log. ``type``: its kind (phase, stage, prompt, ack, note, camera ...);
    ``text``: what happened, for people. The typed fields, for programs (None where they do not apply):
    ``stage``: the stage a stage event enters (STAGE_NAMES); ``end_reason``: why the trial ended, on the
    event that ends it (:class:`EndReason`); ``prompt_kind``: the prompt's kind for prompt and ack events."""

    t_s: float | None
    type: str
    text: str
    prompt_kind: str | None = None
    stage: str | None = None
    end_reason: str | None = None

    @classmethod
    def from_log(cls, ev: LogEvent) -> EventMessage:
        return cls(round(float(ev.t_s), 4), ev.type, ev.text, prompt_kind=ev.prompt_kind, stage=ev.stage,
                   end_reason=ev.end_reason)

    def public(self) -> dict:
        """The event as the API and the browser see it (docs/api.md, "Events")."""
        return {"t_s": self.t_s, "type": self.type, "text": self.text, "stage": self.stage,
                "end_reason": self.end_reason, "prompt_kind": self.prompt_kind}

    def to_json(self, trial_id: int) -> dict:
        return {"type": "event", "trial_id": trial_id, "event": self.public()}


@dataclass(slots=True)
class Prompt:
    """A prompt fell due at ``due_at_s`` (track time, s): ``kind`` names the acknowledgement that answers it."""

    kind: str
    due_at_s: float

    @property
    def text(self) -> str:
        return PROMPTS[self.kind]

    def public(self) -> dict:
        return {"kind": self.kind, "text": self.text, "due_at_s": self.due_at_s}

    def to_json(self, trial_id: int) -> dict:
        return {"type": "prompt", "trial_id": trial_id, **self.public()}


@dataclass(slots=True)
class NextPrompt:
    """The next timed prompt of the running trial (docs/method.md §2): ``kind`` falls due at ``due_at_s``
    (track time, s) if the timeline gets there; both None when no prompt is timed. The worker sends one
    whenever it changes, so the panel counts down without a copy of the timeline."""

    kind: str | None
    due_at_s: float | None

    def public(self) -> dict:
        return {"kind": self.kind, "text": None if self.kind is None else PROMPTS[self.kind],
                "due_at_s": self.due_at_s}

    def to_json(self, trial_id: int) -> dict:
        return {"type": "next_prompt", "trial_id": trial_id, **self.public()}


@dataclass(slots=True)
class StepDurations:
    """Compute time of control steps (s), in order, since the last such message; ``late_s``: how much
    later than its schedule each of them started (s)."""

    durations_s: list[float]
    late_s: list[float] = field(default_factory=list)


@dataclass(slots=True)
class Finish:
    """The trial has ended. ``detail``: the reason in words (when ``reason`` is FAILED: the error in one
    line, or why the trial could not go on, e.g. a full data disk); ``summary``: its TrialSummary
    (controller/analysis/summary.py, docs/method.md §8; JSON-safe), None if aborted (or failed without the steps to summarise); ``error``: the traceback if the
    controller raised."""

    reason: EndReason
    detail: str | None = None
    summary: TrialSummary | None = None
    error: str | None = None


@dataclass(slots=True)
class TankHealth:
    """The tank's state besides the step (every half second of wall time): the robot link (``None``
    without one: connected, age of the last odometry report, round trip), the end-to-end latency (frame
    captured -> command sent, median and p99), and tracking quality (frames, frames lost, targets being
    predicted, identity confidence) with ``poor`` when the panel should warn, and the track file's disk
    (``None`` while it takes every flush; else its problem, the steps waiting in memory: TrackWriter's
    ``storage_state``). Times in s."""

    link: LinkState | None
    latency: Latency | None
    tracking: TrackingState | None
    track: TrackStorageState | None = None
    video: VideoState | None = None  # the video recorder's state, shown with the tracking (docs/video.md)

    def to_json(self, tank: str) -> dict:
        return {"type": "health", "tank": tank, "link": None if self.link is None else self.link.to_json(),
                "latency": None if self.latency is None else self.latency.to_json(),
                "tracking": None if self.tracking is None else self.tracking.to_json(self.video),
                "track": self.track}


@dataclass(slots=True)
class CameraFrame:
    """The camera's picture, scaled and JPEG-encoded (a few per second, never in the control step).
    ``width_px``/``height_px``: the camera's full size (the calibration's pixels); ``scale``: JPEG px
    per camera px."""

    jpeg: bytes
    width_px: int
    height_px: int
    scale: float
    t_s: float


WorkerMessage = (Started | Error | Telemetry | TracePoint | EventMessage | Prompt | NextPrompt | StepDurations | TankHealth
                 | CameraFrame | Finish)


# -- service -> worker ------------------------------------------------------------------------------------
@dataclass(slots=True)
class Stop:
    """End the trial at its next step; its data are kept and analysed."""

    reason: str


@dataclass(slots=True)
class Abort:
    """End the trial at its next step; the track is kept, the trial does not count."""

    reason: str


@dataclass(slots=True)
class Acknowledge:
    """The experimenter has done what the prompt ``kind`` asked."""

    kind: str


@dataclass(slots=True)
class EmergencyStop:
    """Hold the robot at once ("stop and hold": no target, speed 0) and end the trial as stopped."""

    reason: str


Command = Stop | Abort | Acknowledge | EmergencyStop


# -- service -> browser -----------------------------------------------------------------------------------
@dataclass(slots=True)
class TankPrompts:
    """The prompts waiting on a tank now (all of them: each message replaces the one before); ``trial_id``:
    its running trial (None when none runs, with no prompts)."""

    tank: str
    tank_kind: str
    trial_id: int | None
    prompts: list[dict]

    def to_json(self) -> dict:
        return {"type": "prompts", "tank": self.tank, "tank_kind": self.tank_kind, "trial_id": self.trial_id,
                "prompts": self.prompts}


@dataclass(slots=True)
class Hello:
    """The first message of a live connection: the followed tank's state (``GET /api/live``) and the prompts
    waiting on every tank."""

    live: dict
    prompts: list[TankPrompts]

    def to_json(self) -> dict:
        return {"type": "hello", "live": self.live, "prompts": [p.to_json() for p in self.prompts]}


@dataclass(slots=True)
class TrialChanged:
    """A trial changed (started, ended ...): ``trial`` is its record as the API gives it (TrialPublic)."""

    trial: dict

    def to_json(self) -> dict:
        return {"type": "trial", "trial": self.trial}


RECORD_CHANGES = ("trial", "note", "session", "queue")


@dataclass(slots=True)
class RecordChange:
    """A trial's record changed, for every page of every tank; ``change`` (RECORD_CHANGES): ``trial`` (it
    started, ended, was excluded or included again), ``note`` (``text``: the note), ``session`` (its session
    fields) or ``queue`` (it was queued, moved or taken off the queue; ``tank``: the tank it is queued to,
    None for any). ``trial_ids``: every trial the change touched, this one first. Small on purpose: a page
    that shows one of them fetches it again."""

    change: str
    trial_id: int
    trial_ids: list[int]
    tank: str | None
    experiment_id: int | None
    fish_id: int | None
    fish_tag: str | None
    status: str | None
    excluded: bool
    text: str | None = None

    @classmethod
    def of(cls, change: str, trial: dict, text: str | None = None,
           trial_ids: list[int] | None = None) -> "RecordChange":
        """From a trial's record as the API gives it (TrialPublic as JSON)."""
        if change not in RECORD_CHANGES:
            raise ValueError(f"unknown record change {change!r}; one of {', '.join(RECORD_CHANGES)}")
        ids = [trial["id"], *(i for i in (trial_ids or ()) if i != trial["id"])]
        tank = trial.get("queued_tank") if change == "queue" else trial.get("tank")
        return cls(change, trial["id"], ids, tank, trial.get("experiment_id"), trial.get("fish_id"),
                   trial.get("fish_tag"), trial.get("status"), bool(trial.get("excluded")), text)

    def to_json(self) -> dict:
        return {"type": "record", "change": self.change, "tank": self.tank, "trial_id": self.trial_id,
                "trial_ids": self.trial_ids, "experiment_id": self.experiment_id, "fish_id": self.fish_id,
                "fish_tag": self.fish_tag, "status": self.status, "excluded": self.excluded, "text": self.text}


@dataclass(slots=True)
class BodySizeRecorded:
    """A fish was measured: ``size`` is the stored body size as the API gives it (BodySizePublic)."""

    fish_tag: str
    size: dict

    def to_json(self) -> dict:
        return {"type": "body_size", "fish_tag": self.fish_tag, **self.size}
