"""The messages between a trial's worker and the service (controller/messages.py): they cross the pipe
unchanged, their JSON carries every field, and stages and phases travel by name."""

from __future__ import annotations

import dataclasses
import json
import math
import pickle

from controller.messages import (
    TRACE_FIELDS,
    Abort,
    Acknowledge,
    EndReason,
    Error,
    EventMessage,
    Finish,
    Prompt,
    Started,
    StepDurations,
    Stop,
    Telemetry,
    TracePoint,
    json_safe,
)
from controller.trial_log import Event as LogEvent
from controller.trial_log import Phase, Stage, StepRow
from controller.world import Pose


def _record(**kw) -> StepRow:
    values = dict(step=12, t_s=0.48, stage=Stage.TRIAL, phase=Phase.LEAD, fish=[Pose(10.123456, 20.5, 1.0), None],
                  robot=Pose(30.0, 40.0, -0.5), target_cm=(50.12345, 60.0), carefulness=0.25,
                  avoidance_score=math.nan, follow_score=0.75, quality=1.0, trial_time_s=0.08)
    values.update(kw)
    return StepRow(**values)


def test_every_message_crosses_the_pipe_unchanged():
    rec = _record()
    messages = [Started(), Error("Traceback ...\nValueError: no camera"), Telemetry.from_step(rec, 3, "fixed"),
                TracePoint.from_step(rec), EventMessage(1.5, "prompt", "door_opened", "door_opened"),
                Prompt("door_opened", 1.5), StepDurations([0.001, 0.002]),
                Finish(EndReason.STOPPED, "stopped by the experimenter", {"n": 1}, None),
                Stop("why"), Abort("why"), Acknowledge("lid_removed")]
    for msg in messages:
        back = pickle.loads(pickle.dumps(msg))
        assert type(back) is type(msg) and back == msg, msg


def test_telemetry_json_has_every_field_by_name_and_no_nan():
    tel = Telemetry.from_step(_record(), 3, "fixed")
    msg = tel.to_json()
    assert msg["type"] == "telemetry"
    assert set(msg) - {"type"} == {f.name for f in dataclasses.fields(Telemetry)}
    assert msg["stage"] == "trial" and msg["phase"] == "lead"  # names, never codes
    assert msg["fish"] == [{"x_cm": 10.123, "y_cm": 20.5, "heading_rad": 1.0}, None]
    assert msg["target_cm"] == [50.123, 60.0] and msg["avoidance_score"] is None
    json.dumps(msg, allow_nan=False)  # raises on NaN


def test_trace_point_fields_are_the_trace_fields():
    p = TracePoint.from_step(_record(fish=[]))
    assert tuple(f.name for f in dataclasses.fields(TracePoint)) == TRACE_FIELDS
    assert p.stage == "trial" and p.phase == "lead" and p.fish_xy is None and p.robot_xy == [30.0, 40.0]


def test_events_and_prompts_carry_the_prompt_kind_as_a_field():
    ev = EventMessage.from_log(LogEvent(4.00001, "ack", "door_opened", prompt_kind="door_opened"))
    assert ev.to_json(9) == {"type": "event", "trial_id": 9,
                             "event": {"t_s": 4.0, "type": "ack", "text": "door_opened", "stage": None,
                                       "end_reason": None, "prompt_kind": "door_opened"}}
    assert EventMessage.from_log(LogEvent(1.0, "phase", "milling -> approach: the fish left")).prompt_kind is None
    assert Prompt("lid_removed", 2.0).to_json(9) == {"type": "prompt", "trial_id": 9, "kind": "lid_removed",
                                                    "text": "Remove the lid of the start box", "due_at_s": 2.0}


def test_an_error_names_its_last_line_and_summaries_become_json_safe():
    assert Error("Traceback (most recent call last):\n  ...\nRuntimeError: the camera did not open\n").line == \
        "RuntimeError: the camera did not open"
    import numpy as np

    assert json_safe({"a": np.float64(1.5), "b": [math.inf, np.array([1, 2])], 3: math.nan}) == \
        {"a": 1.5, "b": [None, [1, 2]], "3": None}


def test_typed_telemetry_gives_the_json_it_always_gave():
    from controller.messages import PoseMessage

    tel = Telemetry.from_step(_record(), 3, "fixed")
    assert tel.fish == [PoseMessage(10.123, 20.5, 1.0), None] and tel.robot == PoseMessage(30.0, 40.0, -0.5)
    back = pickle.loads(pickle.dumps(tel))
    assert back == tel and isinstance(back.robot, PoseMessage)
    # the wire shape of docs/api.md ("telemetry"), byte for byte as before the poses were typed
    assert json.dumps(back.to_json(), sort_keys=True) == json.dumps({
        "type": "telemetry", "trial_id": 3, "step": 12, "t_s": 0.48, "trial_time_s": 0.08, "stage": "trial",
        "phase": "lead", "mode": "fixed", "fish": [{"x_cm": 10.123, "y_cm": 20.5, "heading_rad": 1.0}, None],
        "robot": {"x_cm": 30.0, "y_cm": 40.0, "heading_rad": -0.5}, "target_cm": [50.123, 60.0],
        "carefulness": 0.25, "avoidance_score": None, "follow_score": 0.75, "quality": 1.0}, sort_keys=True)
