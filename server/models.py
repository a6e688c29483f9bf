"""Tables and API schemas (SQLModel): for each resource Base -> Create / Update -> table -> Public.

Tables: fish, body_size, experiment, trial, trial_event. Times are stored as UTC and sent with a "Z".
The schema itself is created by the migrations in migrations/versions/ (0001_initial.py, 0002_results.py,
...); keep the two in step (tests/server/test_migrations.py compares them).
"""

from __future__ import annotations

from datetime import date, datetime, timezone
from typing import Annotated, Any, Literal

from pydantic import ConfigDict, PlainSerializer, StrictFloat, field_validator, model_validator
from sqlalchemy import JSON, Column, Index, false, text
from sqlmodel import Field, SQLModel

from controller.config import MAX_TRIAL_DURATION_S
from controller.experimenter import PROMPTS
from server import input_rules
from server.api_document import one_of_required
from controller.modes import CONTROL_MODES, MODES, Mode
from controller.statuses import TRIAL_STATUSES, TrialStatus

EXPERIMENT_KINDS = ("experiment", "pretrial")  # a pre-trial runs the competent mode only
ACK_KINDS = tuple(PROMPTS)  # an acknowledgement answers the prompt of the same kind
EVENT_TYPES = (*ACK_KINDS, "note")

# The same lists as validation types (a Literal of a tuple is a Literal of its items).
ControlMode = Literal[CONTROL_MODES]
TrialStatusName = Literal[tuple(s.value for s in TRIAL_STATUSES)]
EventType = Literal[EVENT_TYPES]
ExperimentKind = Literal["experiment", "pretrial"]
ModeName = Literal[MODES]
Sex = Literal["female", "male", "unknown"]

# SQL conditions shared by the tables' partial unique indexes and by scheduling (text, so that the
# migration can use exactly the same).
TRIAL_HOLDS_FISH_SQL = "status != 'aborted'"  # an aborted trial does not count: its fish is free again
TRIAL_RUNNING_SQL = "status = 'running'"


def utcnow() -> datetime:
    """Now, in UTC (aware; the database gives times back in UTC)."""
    return datetime.now(timezone.utc)


def _utc_iso(d: datetime | None) -> str | None:
    if d is None:
        return None
    if d.tzinfo is not None:
        d = d.astimezone(timezone.utc).replace(tzinfo=None)
    return d.isoformat(timespec="milliseconds") + "Z"


UTCDateTime = Annotated[datetime, PlainSerializer(_utc_iso, return_type=str)]


class _Input(SQLModel):
    """Request bodies refuse unknown keys, so a typo is a 422 naming the key; numbers must be numbers,
    text may not hold control characters or bidirectional overrides, a tag is plain (server/input_rules.py)."""

    model_config = ConfigDict(extra="forbid", str_strip_whitespace=True, json_schema_extra=input_rules.schema_rules)

    @field_validator("*", mode="before")
    @classmethod
    def _input_rules(cls, v, info):
        return input_rules.check_value(info.field_name, cls.model_fields[info.field_name].annotation, v)


# -------------------------------------------------------------------------------------------- fish
class FishBase(SQLModel):
    tag: str = Field(min_length=1, max_length=64)
    holding_tank: str | None = Field(default=None, max_length=64)
    sex: str | None = Field(default=None, max_length=16)
    arrived_on: date | None = None
    notes: str | None = Field(default=None, max_length=2000)


def _not_in_the_future(d: date | None) -> date | None:
    if d is not None and d > date.today():
        raise ValueError(f"{d.isoformat()} is in the future; enter the day the fish arrived")
    return d


class FishCreate(FishBase, _Input):
    tag: str = Field(min_length=1, max_length=64)
    sex: Sex | None = None

    _arrived_not_in_the_future = field_validator("arrived_on")(_not_in_the_future)


class FishUpdate(_Input):
    tag: str = Field(default=None, min_length=1, max_length=64)  # may be left out, not null
    holding_tank: str | None = Field(default=None, max_length=64)
    sex: Sex | None = None
    arrived_on: date | None = None
    notes: str | None = Field(default=None, max_length=2000)

    _arrived_not_in_the_future = field_validator("arrived_on")(_not_in_the_future)


class Fish(FishBase, table=True):
    id: int | None = Field(default=None, primary_key=True)
    tag: str = Field(max_length=64, unique=True, index=True)
    created_at: datetime = Field(default_factory=utcnow)


class FishPublic(FishBase):
    id: int
    created_at: UTCDateTime
    trial_id: int | None = None  # the trial that holds this fish (queued, running or done), if any
    trial_status: str | None = None
    standard_length_mm: float | None = None  # the latest body size
    standard_length_measured_at: UTCDateTime | None = None  # when it was measured


# -------------------------------------------------------------------------------------- body sizes
class BodySizeBase(SQLModel):
    standard_length_mm: float = Field(ge=5.0, le=80.0)


class BodySizeCreate(BodySizeBase, _Input):
    notes: str | None = Field(default=None, max_length=500)


class BodySize(BodySizeBase, table=True):
    __tablename__ = "body_size"

    id: int | None = Field(default=None, primary_key=True)
    fish_id: int = Field(foreign_key="fish.id", index=True, ondelete="CASCADE")
    measured_at: datetime = Field(default_factory=utcnow)
    notes: str | None = Field(default=None, max_length=500)


class BodySizePublic(BodySizeBase):
    id: int
    fish_id: int
    measured_at: UTCDateTime
    notes: str | None = None


# ------------------------------------------------------------------------------------- experiments
class ExperimentBase(SQLModel):
    name: str = Field(min_length=1, max_length=120)
    kind: str = Field(default="experiment", max_length=16)  # EXPERIMENT_KINDS
    control_mode: str | None = Field(default=None, max_length=16)  # None for a pre-trial
    trial_duration_s: float = Field(default=600.0, ge=1.0, le=MAX_TRIAL_DURATION_S)
    first_mode: str = Field(default=Mode.COMPETENT, max_length=16)
    description: str | None = Field(default=None, max_length=2000)
    # the pre-trial experiment whose carefulness mean and distribution the control trials use
    reference_experiment_id: int | None = None


MODE_NAME_MAX = 16  # the width of the mode columns (experiment.control_mode, first_mode, trial.mode)


def experiment_control_names() -> list[str]:
    """The leaders an experiment may compare with the competent robot (controller/leaders.py): the paper's
    control modes, then every plug-in leader this process knows whose name fits the mode columns."""
    from controller.leaders import control_leader_names

    return [n for n in control_leader_names() if len(n) <= MODE_NAME_MAX]


def _experiment_rules(schema: dict, cls=None) -> None:
    """The cross-field rules of ExperimentCreate in its schema: a pre-trial has no control mode, first mode
    (other than competent) or reference; an experiment has a control mode and starts with competent or it."""
    input_rules.schema_rules(schema)
    pretrial = {"required": ["kind"], "properties": {
        "kind": {"const": "pretrial"}, "control_mode": {"type": "null"}, "first_mode": {"const": Mode.COMPETENT},
        "reference_experiment_id": {"type": "null"}}}
    controls = experiment_control_names()  # the paper's control modes and the plug-in leaders of this process
    first = [{"properties": {"first_mode": {"const": Mode.COMPETENT}}}] + [
        {"required": ["first_mode"], "properties": {"control_mode": {"const": m}, "first_mode": {"const": m}}}
        for m in controls]
    experiment = {"required": ["control_mode"], "properties": {
        "kind": {"const": "experiment"}, "control_mode": {"enum": controls}}, "anyOf": first}
    schema["oneOf"] = [pretrial, experiment]


class ExperimentCreate(ExperimentBase, _Input):
    model_config = ConfigDict(json_schema_extra=_experiment_rules)

    name: str = Field(min_length=1, max_length=120)
    kind: ExperimentKind = "experiment"
    control_mode: str | None = Field(default=None, min_length=1, max_length=MODE_NAME_MAX)  # any leader but competent
    first_mode: str = Field(default=Mode.COMPETENT, min_length=1, max_length=MODE_NAME_MAX)
    reference_experiment_id: int | None = Field(default=None, ge=1)

    @field_validator("control_mode", mode="after")
    @classmethod
    def _control_mode_is_a_leader(cls, v: str | None) -> str | None:
        controls = experiment_control_names()
        if v is not None and v not in controls:
            raise ValueError(f"{v!r} names no leader to compare with the competent robot; choose one of "
                             f"{', '.join(controls)} (GET /api/meta: leaders)")
        return v

    @model_validator(mode="after")
    def _first_mode_is_one_of_the_two(self) -> "ExperimentCreate":
        if self.kind == "pretrial":
            if self.control_mode is not None or self.first_mode != Mode.COMPETENT:
                raise ValueError("a pretrial runs the competent mode only: leave out control_mode and first_mode")
            if self.reference_experiment_id is not None:
                raise ValueError("a pretrial has no reference_experiment_id (it makes the reference)")
            return self
        if self.control_mode is None:
            raise ValueError("an experiment needs control_mode: 'fixed', 'random' or 'inverse' (or a plug-in leader)")
        if self.first_mode not in (Mode.COMPETENT, self.control_mode):
            raise ValueError(
                f"first_mode must be 'competent' or the control mode {self.control_mode!r}, "
                f"not {self.first_mode!r}"
            )
        return self


class SessionFieldType(_Input):
    """One session field of an experiment's trials: text, or a number with its unit (server/session_values.py)."""

    name: str = Field(min_length=1, max_length=60)
    kind: Literal["text", "number"] = "text"
    unit: str | None = Field(default=None, max_length=20)




class ExperimentUpdate(_Input):
    name: str = Field(default=None, min_length=1, max_length=120)  # may be left out, not null
    description: str | None = Field(default=None, max_length=2000)
    archived: bool | None = None
    # names (text fields) or {name, kind: text|number, unit}; null: the defaults (server/session_values.py)
    session_fields: list[Annotated[str, Field(min_length=1, max_length=60)] | SessionFieldType] | None = Field(
        default=None, max_length=20)


class Experiment(ExperimentBase, table=True):
    id: int | None = Field(default=None, primary_key=True)
    name: str = Field(max_length=120, unique=True, index=True)
    kind: str = Field(default="experiment", max_length=16, sa_column_kwargs={"server_default": "experiment"})
    reference_experiment_id: int | None = Field(default=None, foreign_key="experiment.id")
    created_at: datetime = Field(default_factory=utcnow)
    archived: bool = Field(default=False, sa_column_kwargs={"server_default": false()})  # set aside
    # names, or {name, kind, unit} objects; None: the defaults (server/session_values.py)
    session_fields: list[Any] | None = Field(default=None, sa_column=Column(JSON))


class ExperimentPublic(ExperimentBase):
    id: int
    created_at: UTCDateTime
    archived: bool = False
    session_fields: list[str]  # the names of the session fields its trials record
    session_field_types: list[dict[str, Any]] = []  # the same as {name, kind: text|number, unit}
    modes: list[str]  # [competent, control_mode]
    counts: dict[str, dict[str, int]]  # mode -> status -> number of trials
    next_mode: str  # the mode the next queued trial gets
    analysed: dict[str, int] = {}  # mode -> trials the results analyse (their N; controller/analysis/counting.py)


# ------------------------------------------------------------------------------------------ trials
class Trial(SQLModel, table=True):
    """One fish's trial in one experiment. ``id`` is also the queue order."""

    __table_args__ = (
        # A fish is held by at most one trial (one that was never started and then aborted frees it).
        Index("uq_trial_fish_held", "fish_id", unique=True,
              sqlite_where=text(TRIAL_HOLDS_FISH_SQL), postgresql_where=text(TRIAL_HOLDS_FISH_SQL)),
        # One trial at a time per tank: at most one running row per tank (server/tank/models.py).
        Index("uq_trial_one_running", "tank", unique=True,
              sqlite_where=text(TRIAL_RUNNING_SQL), postgresql_where=text(TRIAL_RUNNING_SQL)),
    )

    id: int | None = Field(default=None, primary_key=True)
    experiment_id: int = Field(foreign_key="experiment.id", index=True)
    fish_id: int = Field(foreign_key="fish.id", index=True)
    mode: str = Field(max_length=16)
    status: str = Field(default=TrialStatus.QUEUED, max_length=16, index=True)
    seed: int
    # the tank that runs (or ran) it: set when it starts (POST /api/trials/{id}/start {"tank": NAME})
    tank: str = Field(default="default", max_length=64, sa_column_kwargs={"server_default": "default"})
    # the tank it is queued to (its queue, GET /api/trials?tank=NAME); None: any tank (default: the default one)
    queued_tank: str | None = Field(default=None, max_length=64)
    created_at: datetime = Field(default_factory=utcnow)
    started_at: datetime | None = None
    ended_at: datetime | None = None
    end_reason: str | None = Field(default=None, max_length=500)
    track_file: str | None = Field(default=None, max_length=500)  # relative to the data folder
    summary: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON))
    # the carefulness values the trial ran with (docs/method.md §4): the fixed value and the 10 bin weights
    fixed_value: float | None = None
    reference_distribution: list[float] | None = Field(default=None, sa_column=Column(JSON))
    queue_rank: int | None = None  # the order of the queued trials (None: by id, the order queued)
    session: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON))  # experimenter, water ...
    run_parameters: dict[str, Any] | None = Field(default=None, sa_column=Column(JSON))  # stored at start
    # the experimenter left it out of the results (PATCH /api/trials/{id}), with the reason
    excluded: bool = Field(default=False, sa_column_kwargs={"server_default": false()})
    excluded_reason: str | None = Field(default=None, max_length=500)


TANK_FIELD_DESCRIPTION = "the tank to queue it to (GET /api/tanks); left out: any tank (it starts on the default tank)"


class TrialQueue(_Input):
    fish_id: int | None = Field(default=None, ge=1)
    tank: str | None = Field(default=None, min_length=1, max_length=64, description=TANK_FIELD_DESCRIPTION)


def _batch_rules(schema: dict, cls=None) -> None:
    input_rules.schema_rules(schema)
    schema.update(one_of_required("count", "fish_ids"))
    schema["properties"]["fish_ids"]["uniqueItems"] = True
    schema["properties"]["fish_ids"]["items"]["minimum"] = 1


class TrialBatch(_Input):
    """Either ``count`` (the next fish due) or ``fish_ids``, not both."""

    model_config = ConfigDict(json_schema_extra=_batch_rules)

    count: int = Field(default=None, ge=1, le=200)  # may be left out, not null
    fish_ids: list[int] = Field(default=None, min_length=1, max_length=200)
    tank: str | None = Field(default=None, min_length=1, max_length=64, description=TANK_FIELD_DESCRIPTION)

    @model_validator(mode="after")
    def _one_of(self) -> "TrialBatch":
        if (self.count is None) == (self.fish_ids is None):
            raise ValueError("give either count or fish_ids")
        if self.fish_ids is not None and len(set(self.fish_ids)) != len(self.fish_ids):
            raise ValueError("fish_ids lists a fish twice")
        return self


class TrialMove(_Input):
    position: int = Field(ge=1, description="the new place in the queue, 1 = next")


def _trial_update_rules(schema: dict, cls=None) -> None:
    """Session fields or an exclusion (or both); excluding needs a reason that is not blank."""
    input_rules.schema_rules(schema)
    schema["anyOf"] = [{"required": ["session"], "properties": {"session": {"type": "object"}}},
                       {"required": ["excluded"], "properties": {"excluded": {"type": "boolean"}}}]
    schema["allOf"] = [{"anyOf": [
        {"properties": {"excluded": {"not": {"const": True}}}},
        {"required": ["excluded_reason"],
         "properties": {"excluded_reason": {"type": "string", "pattern": input_rules.NONBLANK_PATTERN}}}]}]


class TrialUpdate(_Input):
    """The trial's session fields, after the fact too (null or empty removes one; a number field takes a
    number or a text with a decimal point or comma), and whether it is excluded from the results (a reason
    is required to exclude; without ``"excluded": true`` a reason is ignored)."""

    model_config = ConfigDict(json_schema_extra=_trial_update_rules)

    # a value is text (at most 200 characters) or a JSON number: a long numeric text is not a number (StrictFloat)
    session: dict[Annotated[str, Field(min_length=1, max_length=60)],
                  Annotated[str, Field(max_length=200)] | StrictFloat | None] | None = Field(default=None, max_length=20)
    excluded: bool | None = None
    excluded_reason: str | None = Field(default=None, max_length=500)

    @model_validator(mode="after")
    def _a_reason_to_exclude(self) -> "TrialUpdate":
        if self.excluded is True and not (self.excluded_reason or "").strip():
            raise ValueError("excluded_reason: say why the trial is excluded (e.g. \"the fish jumped out\")")
        if self.session is None and self.excluded is None:
            raise ValueError("give session (the session fields) or excluded (with excluded_reason)")
        return self


class PromptPublic(SQLModel):
    kind: str
    text: str
    due_at_s: float | None
    acknowledged: bool


class TrialEventPublic(SQLModel):
    """One event of a trial's log (docs/api.md, "Events"): ``text`` for people, the typed fields for
    programs (null where they do not apply)."""

    t_s: float | None
    type: str
    text: str
    stage: str | None = Field(default=None, description="stage events: the stage entered")
    end_reason: str | None = Field(default=None, description="the event that ends the trial: why")
    prompt_kind: str | None = Field(default=None, description="prompt and ack events: the prompt's kind")


class TrialPublic(SQLModel):
    id: int
    experiment_id: int
    fish_id: int
    fish_tag: str
    mode: str
    status: str
    queue_position: int | None
    seed: int
    tank: str = "default"  # the tank that runs or ran it
    queued_tank: str | None = None  # the tank it is queued to (None: any tank; starts on the default tank)
    created_at: UTCDateTime
    started_at: UTCDateTime | None
    ended_at: UTCDateTime | None
    end_reason: str | None
    track_available: bool
    video_available: bool = False  # the camera's video beside the track (GET /api/trials/{id}/video)
    prompts: list[PromptPublic]
    events: list[TrialEventPublic]
    summary: dict[str, Any] | None
    fixed_value: float | None = None  # the carefulness values the trial runs with (None: the mode uses none)
    reference_distribution: list[float] | None = None
    experiment_name: str = ""
    session: dict[str, Any] = {}  # the session fields recorded (experimenter, water temperature ...)
    run_parameters: dict[str, Any] | None = None  # tank, sim speed, software version, configuration
    excluded: bool = False  # left out of the results by the experimenter
    excluded_reason: str | None = None


# ------------------------------------------------------------------------------------ trial events
def _event_rules(schema: dict, cls=None) -> None:
    """A note needs a text (not blank); an acknowledgement may carry one."""
    input_rules.schema_rules(schema)
    schema["anyOf"] = [
        {"properties": {"type": {"enum": list(ACK_KINDS)}}},
        {"required": ["text"], "properties": {"type": {"const": "note"},
                                              "text": {"type": "string", "pattern": input_rules.NONBLANK_PATTERN}}},
    ]


class TrialEventCreate(_Input):
    model_config = ConfigDict(json_schema_extra=_event_rules)

    type: EventType
    text: str | None = Field(default=None, max_length=2000)

    @field_validator("text")
    @classmethod
    def _strip(cls, v: str | None) -> str | None:
        return v.strip() if v is not None else None

    @model_validator(mode="after")
    def _note_has_text(self) -> "TrialEventCreate":
        if self.type == "note" and not self.text:
            raise ValueError("a note needs a text")
        return self


class TrialEvent(SQLModel, table=True):
    """The trial's record of prompts, acknowledgements, phase changes and notes.

    ``t_s`` is the time in the track (s since the fish was placed in the box); None for entries made
    outside a running trial (notes before or after). ``source``: controller or api.
    """

    __tablename__ = "trial_event"

    id: int | None = Field(default=None, primary_key=True)
    trial_id: int = Field(foreign_key="trial.id", index=True, ondelete="CASCADE")
    t_s: float | None = None
    type: str = Field(max_length=32)
    text: str = Field(default="", max_length=2000)
    # the typed fields of controller/trial_log.py: Event (migration 0008); null where they do not apply
    stage: str | None = Field(default=None, max_length=32)
    end_reason: str | None = Field(default=None, max_length=16)
    prompt_kind: str | None = Field(default=None, max_length=32)
    source: str = Field(default="controller", max_length=16)
    created_at: datetime = Field(default_factory=utcnow)

    @classmethod
    def of_message(cls, trial_id: int, ev, source: str = "controller") -> "TrialEvent":
        """The row of a controller event (controller.messages.Event or controller.trial_log.Event)."""
        return cls(trial_id=trial_id, t_s=None if ev.t_s is None else float(ev.t_s), type=ev.type,
                   text=ev.text[:2000], stage=ev.stage, end_reason=ev.end_reason, prompt_kind=ev.prompt_kind,
                   source=source)

    def public(self) -> TrialEventPublic:
        return TrialEventPublic(t_s=self.t_s, type=self.type, text=self.text, stage=self.stage,
                                end_reason=self.end_reason, prompt_kind=self.prompt_kind)
