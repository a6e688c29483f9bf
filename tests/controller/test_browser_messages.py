"""The service's own messages to the browser (controller/messages.py, docs/api.md "Live messages"): the JSON
each gives, and the record change built from a trial as the API gives it."""

from __future__ import annotations

import pytest

from controller.messages import BodySizeRecorded, Hello, RecordChange, TankPrompts, TrialChanged

TRIAL = {"id": 7, "tank": "b", "queued_tank": None, "experiment_id": 2, "fish_id": 5, "fish_tag": "G-5",
         "status": "completed", "excluded": True}


def test_a_record_change_names_the_trial_first_and_the_tank_it_is_on_or_queued_to():
    note = RecordChange.of("note", TRIAL, "jumped", trial_ids=[9, 7, 8]).to_json()
    assert note == {"type": "record", "change": "note", "tank": "b", "trial_id": 7, "trial_ids": [7, 9, 8],
                    "experiment_id": 2, "fish_id": 5, "fish_tag": "G-5", "status": "completed", "excluded": True,
                    "text": "jumped"}
    queued = RecordChange.of("queue", TRIAL | {"queued_tank": "a"}).to_json()
    assert (queued["tank"], queued["trial_ids"], queued["text"]) == ("a", [7], None)
    with pytest.raises(ValueError, match="one of trial, note, session, queue"):
        RecordChange.of("moved", TRIAL)


def test_hello_prompts_trial_and_body_size_messages():
    waiting = TankPrompts("b", "sim-manual", 7, [{"kind": "door_opened", "text": "Open the door"}])
    idle = TankPrompts("a", "sim", None, [])
    assert Hello({"trial": None}, [waiting, idle]).to_json() == {
        "type": "hello", "live": {"trial": None},
        "prompts": [{"type": "prompts", "tank": "b", "tank_kind": "sim-manual", "trial_id": 7,
                     "prompts": [{"kind": "door_opened", "text": "Open the door"}]},
                    {"type": "prompts", "tank": "a", "tank_kind": "sim", "trial_id": None, "prompts": []}]}
    assert TrialChanged(TRIAL).to_json() == {"type": "trial", "trial": TRIAL}
    assert BodySizeRecorded("G-5", {"standard_length_mm": 21.5, "fish_id": 5}).to_json() == {
        "type": "body_size", "fish_tag": "G-5", "standard_length_mm": 21.5, "fish_id": 5}
