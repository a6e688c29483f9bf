"""What the browser needs to name and draw things, from the one place each is defined (GET /api/meta).

Modes (controller/modes.py), trial statuses (server/models.py), prompts and their texts
(controller/experimenter.py), stages and phases (controller/record.py), the trace's fields and interval
(controller/messages.py), and the tank's geometry from the service's configuration.
"""

from __future__ import annotations

from controller.config import TanksideConfig
from controller.geometry import Tank, milling_centre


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
