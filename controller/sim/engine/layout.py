"""The layouts of the engine's parameter and state arrays, and the record codes (controller.trial_log).

Each name list gives one array's layout (the fields of the typed records GuppyParams, GuppyState and
TrialParams, and the engine's own states); its index constants (``G_<name>``, ``GS_``, ``B_``, ``BS_``, ``TS_``)
are module constants, which numba freezes at compile time (this file is part of the engine's cache
key, controller/sim/engine/cache.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple

from controller.sim.guppy_records import GuppyParams, GuppyState

# ---------------------------------------------------------------------------------------------- parameters
# the guppy's parameters and state: the fields of its typed records (controller.sim.guppy_records)
GUPPY_PARAMS = GuppyParams._fields
GUPPY_STATE = GuppyState._fields


class TrialParams(NamedTuple):
    """The behaviour's, the scores' and the timeline's parameters of one compiled trial
    (controller.sim.compiled_trial.compiled_inputs builds it; cm, s, cm/s, rad; flags 0/1)."""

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
    care_initial: float
    care_eta: float
    care_base: float
    care_printed: float
    care_sign: float
    fixed_value: float
    trial_duration_s: float
    sc_lo: float
    sc_hi: float
    sc_zone: float
    sc_beta_e: float
    sc_scale_e: float
    sc_beta_o: float
    sc_scale_o: float
    sc_decay_o: float
    sc_e0: float
    sc_o0: float
    acclimatisation_s: float
    lid_after_s: float
    box_after_s: float
    max_emergence_s: float
    reaction_s: float
    body_length_cm: float
    tank_bcx: float
    tank_bcy: float
    tank_sx: float
    tank_sy: float
    tank_leg: float
    robot_core_r: float
    robot_core_half: float
    max_push_cm: float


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
