"""What the browser needs to name and draw things, from the one place each is defined (GET /api/meta).

Modes (controller/modes.py), trial statuses (controller/statuses.py), the summary's labels and units
(controller/analysis/measures.py), prompts and their texts
(controller/experimenter.py), stages and phases (controller/trial_log.py), the trace's fields and interval
(controller/messages.py), the kinds of tank and tracking (server/tank/models.py), and the tank's geometry
from the service's configuration.
"""

from __future__ import annotations

from controller.analysis.measures import MEASURES
from controller.config import TanksideConfig
from controller.experimenter import PROMPTS, PROMPTS_DONE
from controller.geometry import Tank, milling_centre
from controller.messages import TRACE_FIELDS, TRACE_INTERVAL_S
from controller.modes import CONTROL_MODES, MODES
from controller.trial_log import PHASE_NAMES, STAGE_NAMES, EndReason
from controller.statuses import DEFAULT_INCLUDED_STATUSES, FINISHED_STATUSES, INCLUDABLE_STATUSES, TRIAL_STATUSES
from controller.leaders import available_leaders
from server.models import experiment_control_names
from server.tank.models import TANK_KINDS, TRACKING_KINDS


def vocabulary(cfg: TanksideConfig) -> dict:
    """GET /api/meta: the names the API uses, in their order, and the tank the service drives."""
    return {
        "modes": list(MODES),  # the paper's four
        "control_modes": list(CONTROL_MODES),  # in the order of experiments 1, 2, 3 (docs/method.md §9)
        # every leader this service knows (controller/leaders.py): the paper's modes and the plug-ins
        "leaders": [spec.as_dict() for spec in available_leaders().values()],
        "experiment_control_modes": experiment_control_names(),  # what an experiment's control_mode may name
        "statuses": [s.value for s in TRIAL_STATUSES],
        "finished_statuses": [s.value for s in FINISHED_STATUSES],  # ended: a trial's end reloads results
        # what an experiment's results may analyse (?include=), and what they analyse by default
        "includable_statuses": [s.value for s in INCLUDABLE_STATUSES],
        "default_included_statuses": [s.value for s in DEFAULT_INCLUDED_STATUSES],
        # the summary's keys as people read them: [{key, label, unit}] (controller/analysis/measures.py)
        "measures": [m.public() for m in MEASURES],
        "end_reasons": [r.value for r in EndReason],
        "prompts": [{"kind": k, "text": PROMPTS[k], "done": PROMPTS_DONE[k]} for k in PROMPTS],
        "stages": list(STAGE_NAMES),
        "phases": list(PHASE_NAMES),
        "trace_fields": list(TRACE_FIELDS),
        "trace_interval_s": TRACE_INTERVAL_S,
        "tank_kinds": list(TANK_KINDS),
        "tracking_kinds": list(TRACKING_KINDS),
        "geometry": tank_geometry(cfg),
    }


def tank_geometry(cfg: TanksideConfig) -> dict:
    """The tank as the panel draws it (cm): walls, start box and door, corner targets, milling circle."""
    tank = Tank.from_config(cfg.tank)
    cx, cy = milling_centre(tank, cfg.protocol)
    return {
        "width_cm": cfg.tank.width_cm,
        "height_cm": cfg.tank.height_cm,
        "box_triangle": [list(p) for p in tank.box_triangle()],
        "door": list(tank.door),
        "corner_targets": [list(p) for p in tank.corner_targets(cfg.lead.corner_inset_cm)],
        "follow_threshold": cfg.analysis.follow_threshold,
        "milling_centre": [cx, cy],
        "milling_radius_cm": cfg.protocol.milling_diameter_cm / 2,
    }
