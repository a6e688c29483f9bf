"""The layouts of the engine's parameter and state arrays, and the record codes (controller.trial_log).

Each name list gives one array's layout (the fields of the typed records GuppyParams, GuppyState and
TrialParams, and the engine's own states); its index constants (``G_<name>``, ``GS_``, ``B_``, ``BS_``, ``TS_``)
are module constants, which numba freezes at compile time (this file is part of the engine's cache
key, controller/sim/engine/cache.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from controller.behaviour.carefulness import CarefulnessParams
from controller.behaviour.machine import BehaviourParams
from controller.geometry import StartBoxParams
from controller.timeline import TimelineParams
from controller.metrics import ScoreParams
from controller.sim.guppy_records import GuppyParams, GuppyState
from controller.sim.world import BodyContactParams

# ---------------------------------------------------------------------------------------------- parameters
# the guppy's parameters and state: the fields of its typed records (controller.sim.guppy_records)
GUPPY_PARAMS = GuppyParams._fields
GUPPY_STATE = GuppyState._fields


# The behaviour's, the scores' and the timeline's parameters of one compiled trial (cm, s, cm/s, rad; flags
# 0/1; controller.sim.compiled_trial.compiled_inputs builds it): the fields of the typed records
# BehaviourParams (Behaviour.params), CarefulnessParams (controller.behaviour.carefulness.carefulness_params),
# ScoreParams (ScoreState.params), TimelineParams (controller/timeline.py, TrialRun.timeline_params), StartBoxParams
# (Tank.start_box_params) and BodyContactParams (SimulatedWorld.contact_params), each list written once,
# where its record is.
TRIAL_RECORDS = (BehaviourParams, CarefulnessParams, ScoreParams, TimelineParams, StartBoxParams, BodyContactParams)
TrialParams = NamedTuple("TrialParams", [(name, float) for record in TRIAL_RECORDS for name in record._fields])


BEHAVIOUR_PARAMS = TrialParams._fields

# the behaviour's state in the compiled trial (controller/sim/engine/behaviour.py; flags 0/1)
BEHAVIOUR_STATE = (
    "phase", "care", "rbin", "rt0", "has_t0", "near_steps", "far_steps", "cap", "avoid", "follow", "primed",
    "sfx", "sfy", "srx", "sry", "corner_index", "has_burst", "burst_x", "burst_y", "burst_is_corner",
    "has_target", "tx", "ty", "cmd_cap",
)
# the timeline's state in the compiled trial (controller/sim/engine/timeline.py; flags 0/1)
TIMELINE_STATE = (
    "box_present", "lid_present", "door_open", "stage", "due_door", "due_lid", "due_box", "prompted_door",
    "prompted_lid", "prompted_box", "lid_prompt_t", "door_open_t", "trial_start_t", "trial_start_step",
    "stop_requested", "end_code",
)


# record codes (controller.trial_log.Stage / Phase)
ST_ACCLIM, ST_EMERGENCE, ST_TRIAL, ST_ENDED = 0, 1, 2, 3
PH_MILLING, PH_APPROACH, PH_LEAD, PH_STOPPED = 0, 1, 2, 3
END_COMPLETED, END_STOPPED = 1, 2


_PI = math.pi
_TWO_PI = 2.0 * math.pi
_SQRT_HALF = math.sqrt(0.5)
_SQRT_TWO = math.sqrt(2.0)

for _prefix, _names in (("G", GUPPY_PARAMS), ("GS", GUPPY_STATE), ("B", BEHAVIOUR_PARAMS),
                        ("BS", BEHAVIOUR_STATE), ("TS", TIMELINE_STATE)):
    for _i, _n in enumerate(_names):
        globals()[f"{_prefix}_{_n.lstrip('_')}"] = _i


__all__ = [n for n in list(globals()) if n[:1].isupper() or (n[:1] == "_" and n[1:2].isupper())]
