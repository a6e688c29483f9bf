"""A tank's live state and prompts (a collaborator of TankService, server/tank/service.py): what GET /api/live shows (the
running or last trial, the hub's last telemetry and trace, pending prompts, health, whether the trial gives
camera pictures, geometry), the tank's ``prompts`` message for every page (the lab-wide prompts), the
acknowledgement of a pending prompt and the time of a note.
"""

from __future__ import annotations

from pathlib import Path

from sqlmodel import Session

from controller.messages import Acknowledge, TankPrompts
from server.db import data_version
from server.errors import Conflict, NotFound
from server.models import Trial
from server.views import trial_public


class LiveView:
    """A tank's live state and prompts: a collaborator of its TankService (``tank``: the running trial,
    set-up, health and camera), with the database, the data folder and the tank's hub."""

    def __init__(self, tank, engine, data_dir: Path, hub) -> None:
        self.tank = tank
        self.engine = engine
        self.data_dir = Path(data_dir)
        self.hub = hub
        self._live_trial: tuple | None = None  # ((trial id, data version), trial dict)

    def acknowledge(self, trial_id: int, kind: str) -> None:
        active = self.tank.active
        if active is None or active.trial_id != trial_id:
            self._require_trial(trial_id)
            raise Conflict(f"trial {trial_id} is not running; acknowledgements are for the running trial")
        if not self.tank.manual:
            raise Conflict(
                "on the simulated tank ('sim') the simulated experimenter acknowledges the prompts; "
                "run the service with --tank sim-manual (or real) to acknowledge them through the API"
            )
        pending = [p.kind for p in list(active.pending_prompts)]
        if kind not in pending:
            raise Conflict(f"no {kind} prompt is pending (pending: {', '.join(pending) or 'none'})")
        active.command(Acknowledge(kind))

    def prompts_message(self, active=None) -> TankPrompts:
        """The lab-wide ``prompts`` message of this tank: the prompts waiting on it now (all of them, so
        that each message replaces the one before); ``active``: the running trial (default: the tank's)."""
        a = self.tank.active if active is None else active
        running = a is not None and a.ended is None
        return TankPrompts(self.tank.name, self.tank.kind, a.trial_id if running else None,
                           [p.public() for p in list(a.pending_prompts)] if running else [])

    def publish_prompts(self, active=None) -> None:
        """Send this tank's ``prompts`` message to every page of every tank (any thread)."""
        self.tank.to_loop(self.hub.publish_lab, self.prompts_message(active).to_json())

    def note_time_s(self, trial_id: int) -> float | None:
        """The track time of a note added now (None if the trial is not running)."""
        active = self.tank.active
        if active is not None and active.trial_id == trial_id:
            return round(active.t_s, 4)
        return None

    def _require_trial(self, trial_id: int) -> None:
        with Session(self.engine) as s:
            if s.get(Trial, trial_id) is None:
                raise NotFound(f"trial {trial_id} not found")

    def live_state(self) -> dict:
        active = self.tank.active
        trial_id = active.trial_id if active is not None else self.tank.last_trial_id
        trial = None
        if trial_id is not None:
            version = data_version.value
            cached = None if self.tank.settings.database_shared else self._live_trial
            if cached is not None and cached[0] == (trial_id, version):
                trial = cached[1]
            else:
                with Session(self.engine) as s:
                    row = s.get(Trial, trial_id)
                    if row is not None:
                        trial = trial_public(s, row, self.data_dir).model_dump(mode="json")
                self._live_trial = ((trial_id, version), trial)
        last = self.hub.last
        pending = [] if active is None else [p.public() for p in list(active.pending_prompts)]
        cam = self.tank.camera
        return {
            "tank": self.tank.kind,
            "tank_name": self.tank.name,
            "health": self.tank.health,
            "camera": active is not None and active.camera,  # the running trial gives camera pictures
            "camera_frame": None if cam is None or active is None else {
                "width_px": cam.width_px, "height_px": cam.height_px, "scale": cam.scale, "t_s": cam.t_s},
            "calibration": self.tank.setup.calibration_json(self.tank.cfg),
            "sim_speed": self.tank.speed,
            "running": active is not None and active.ended is None,
            "end_pending": active is not None and active.end_pending,  # ended; its end not stored yet
            "trial": trial,
            "stage": last["stage"] if last else None,
            "last": last,
            "trace": self.hub.trace_copy(),
            "pending_prompts": pending,
            # the next timed prompt ({kind, text, due_at_s}; kind None: none is timed), from the worker
            "next_prompt": None if active is None or active.ended is not None or active.next_prompt is None
            else active.next_prompt.public(),
            "geometry": self.tank.geometry,
            "viewer_url": self.tank.viewer_url,
            "clients": [{"queued": c.queue.qsize(), "dropped": c.dropped} for c in list(self.hub.clients)],
        }

    def trace(self, trial_id: int) -> dict | None:
        """The running trial's trace from memory (None if ``trial_id`` is not running)."""
        active = self.tank.active
        if active is not None and active.trial_id == trial_id:
            return self.hub.trace_copy()
        return None
