"""The simulated tank the tracking tests film: the fish's response to the replica and the robot's speed
ramps and turning as they were when the tests' scenes were chosen (tests/support/data/tracking_scene_model.json).

The tracking tests need scenes with contacts (fish on fish in the crowded start box, the robot chasing a
fish), not the newest fit of the in-silico population: refitting the fish's response to the replica to the
paper (docs/guppy-model.md, "Fitted to the paper") or calibrating the robot (docs/robot.md) redraws every
seeded scene, and a test would then check the tracker on other frames than the ones its bounds were set on.
The swimming kinematics and everything else stay the configuration's defaults.
"""

from __future__ import annotations

import json
from pathlib import Path

from controller.config import TanksideConfig, load_config

SCENE_MODEL = Path(__file__).resolve().parent / "data" / "tracking_scene_model.json"


def scene_config(overrides: dict | None = None) -> TanksideConfig:
    """The configuration of a tracking test's scene: the frozen [guppy] response and [robot] ramps and
    turning, then ``overrides`` (section -> {key: value})."""
    frozen = json.loads(SCENE_MODEL.read_text())
    merged = {section: dict(values) for section, values in frozen.items()}
    for section, values in (overrides or {}).items():
        merged.setdefault(section, {}).update(values)
    return load_config(overrides=merged)
