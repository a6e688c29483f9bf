"""The tank controller inside the service: one trial at a time, paced, streamed and stored.

A trial runs in its own worker process (server/tank/trial_process.py starts it, server/tank/worker.py runs
controller.pacing.PacedRunner stepping controller.loop's TrialRun), so the control loop never waits for
the service's GIL. The worker sends the typed messages of controller/messages.py over a pipe; one reader
thread here hops them onto the event loop with ``loop.call_soon_threadsafe`` (to the hub, server/live.py)
and hands database writes to one writer thread. So neither a slow WebSocket client nor a slow request
can delay a control step.

- tank ``sim``: the simulated tank; the simulated experimenter acknowledges the prompts by itself.
- tank ``sim-manual``: the simulated tank, but prompts wait for POST /api/trials/{id}/events, as on a
  real tank.
- tank ``real``: the real tank (controller.hardware.real_trial: camera, tracker, UDP robot link), in real
  time; prompts wait for the API. The camera is opened by each trial's worker; a camera that does not
  open refuses the start (409, the trial stays queued).

When a trial ends its status, end reason and summary (docs/method.md §8) are stored with the track's path.
At start (:meth:`TankService.recover`) a trial left ``running`` by a crash is marked ``interrupted``; its
track (flushed every second while it ran) is read and analysed (server/tank/track_reading.py), and events
missing from the database are taken from it.
"""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

from sqlmodel import Session

from controller.config import TanksideConfig
from controller.messages import (
    CameraFrame,
    EventMessage,
    Finish,
    NextPrompt,
    Prompt,
    StepDurations,
    Stop,
    TankHealth,
    TankPrompts,
    Telemetry,
    TracePoint,
)
from server.tank.active_trial import ActiveTrial
from server.durable import DurableWriter
from server.live import TelemetryHub
from server.models import Trial, TrialEvent
from server.scheduling import trials_waiting
from server.settings import Settings
from server.tank.end import WAIT_FOR_END_S, TrialEnder
from server.tank.live_state import LiveView
from server.tank.setup import TankSetup
from server.tank.start import TrialStarter
from server.tank.trial_process import start_fork_server_in_background
from server.views import trial_public
from server.vocabulary import tank_geometry

log = logging.getLogger("tankside.tank")

SHUTDOWN_WITHIN_S = 6.0  # a tank's part of the shutdown (SIGTERM: the service exits within 10 s)


class TankService:
    """Runs trials on the tank, one at a time. Thread-safe: start/stop/acknowledge come from request
    threads, the worker's messages from the reader thread; the hub is touched only on the event loop.

    It holds the tank's state (set-up, configuration, the running trial, the lock) and reads the worker;
    its collaborators get explicit references: ``starter`` (server/tank/start.py), ``ender``
    (server/tank/end.py: stop, abort, emergency stop, the stored end, recovery) and ``live``
    (server/tank/live_state.py: GET /api/live, prompts, acknowledgements)."""

    def __init__(self, settings: Settings, engine, hub: TelemetryHub, cfg: TanksideConfig, loop,
                 setup: TankSetup | None = None, leases=None) -> None:
        self.settings = settings
        self.leases = leases  # server/tank/leases.py: one driver per tank across services (None: alone)
        self.engine = engine
        self.hub = hub
        self.cfg = cfg
        self.loop = loop
        self.data_dir = Path(settings.data_dir)
        self.configure(setup or TankSetup.from_settings(settings), cfg)
        self.health: dict | None = None  # the last TankHealth (robot link, latency, tracking quality)
        self.camera: CameraFrame | None = None  # the camera's latest picture (scaled JPEG)
        self.geometry = tank_geometry(cfg)
        self.viewer_url: str | None = None
        self.active: ActiveTrial | None = None
        self.last_trial_id: int | None = None
        self.stopping = False
        self.last_steps: list[float] = []  # compute time of each control step of the last trial (s)
        self.last_late: list[float] = []  # how late each of its steps started (s)
        self.lock = threading.Lock()
        # events, trial ends (and the audit log, server/access/audit.py): in order, retried until stored
        self.writer = DurableWriter("tankside-db")
        # telemetry: at most settings.telemetry_hz messages per second of wall time (0.9: timing jitter)
        self.min_publish_s = 0.9 / settings.telemetry_hz
        self.starter = TrialStarter(self, engine, settings, hub)
        self.ender = TrialEnder(self, engine, self.data_dir, self.writer)
        self.live = LiveView(self, engine, self.data_dir, hub)
        if trials_waiting(engine, self.name):
            start_fork_server_in_background()  # (else when a trial is queued: server/routes/experiments.py)

    # -- what requests call: handed to the collaborators ------------------------------------------------
    def start(self, trial_id: int) -> None:
        self.starter.start(trial_id)

    def stop(self, trial_id: int, *, abort: bool = False) -> None:
        self.ender.stop(trial_id, abort=abort)

    def emergency_stop(self) -> dict:
        return self.ender.emergency_stop()

    def recover(self, tanks: list[str] | None = None) -> list[int]:
        return self.ender.recover(tanks)

    def acknowledge(self, trial_id: int, kind: str) -> None:
        self.live.acknowledge(trial_id, kind)

    def prompts_message(self, active=None) -> TankPrompts:
        return self.live.prompts_message(active)

    def publish_prompts(self, active=None) -> None:
        self.live.publish_prompts(active)

    def note_time_s(self, trial_id: int) -> float | None:
        return self.live.note_time_s(trial_id)

    def live_state(self) -> dict:
        return self.live.live_state()

    def trace(self, trial_id: int) -> dict | None:
        return self.live.trace(trial_id)

    def configure(self, setup: TankSetup, cfg: TanksideConfig) -> None:
        """The tank's set-up and configuration (at start, or edited between trials: server/tank/registry.py)."""
        self.setup = setup
        self.name = setup.name
        self.kind = setup.kind
        self.cfg = cfg
        self.manual = setup.kind != "sim"
        self.speed = 1.0 if setup.kind == "real" else setup.sim_speed  # the real tank: real time
        self.geometry = tank_geometry(cfg)

    def to_loop(self, fn, *args) -> None:
        try:
            self.loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:  # the loop has closed (service shutting down)
            pass

    def publish_trial(self, session: Session, trial: Trial, change: str = "trial",
                      trial_ids: list[int] | None = None) -> dict:
        """``trial`` changed: its ``trial`` message to this tank's pages, a ``record`` message (``change``,
        controller.messages.RecordChange) to every page."""
        pub = trial_public(session, trial, self.data_dir).model_dump(mode="json")
        self.to_loop(self.hub.publish_trial, pub, change, trial_ids)
        return pub

    # -- the worker's messages (the reader thread) -------------------------------------------------------
    def read_worker(self, a: ActiveTrial) -> None:
        hub, to_loop, trial_id = self.hub, self.to_loop, a.trial_id
        finish: Finish | None = None
        for msg in a.process.messages():
            match msg:
                case Telemetry():
                    a.t_s = msg.t_s
                    to_loop(hub.publish_telemetry, msg)
                case TracePoint():
                    to_loop(hub.add_trace_point, msg)
                case EventMessage():
                    if msg.type == "ack":
                        a.pending_prompts = [p for p in a.pending_prompts if p.kind != msg.prompt_kind]
                    self.writer.submit(self._store_event, trial_id, msg, what=f"an event of trial {trial_id}")
                    to_loop(hub.publish_event, trial_id, msg)
                    if msg.type == "ack":
                        self.publish_prompts(a)  # every page, whatever tank it follows
                case Prompt():
                    a.pending_prompts = [*a.pending_prompts, msg]
                    to_loop(hub.publish_prompt, trial_id, msg)
                    self.publish_prompts(a)
                case NextPrompt():
                    a.next_prompt = msg
                    to_loop(hub.publish, msg.to_json(trial_id))
                case StepDurations():
                    a.step_durations_s.extend(msg.durations_s)
                    a.step_late_s.extend(msg.late_s)
                case TankHealth():
                    # and whether the trial gives camera pictures (its Started), for the camera view
                    health = {**msg.to_json(self.name), "camera": a.camera}
                    self.health = health
                    to_loop(hub.publish, health)
                case CameraFrame():
                    self.camera = msg
                case Finish():
                    finish = msg
        end = self.ender.end_of(a, finish)
        a.ended = finish
        self.publish_prompts(a)  # an ended trial has no prompts waiting
        a.worker_done.set()

        def refused(err) -> None:
            from sqlalchemy.exc import OperationalError

            from server.errors import database_problem

            a.store_refused = database_problem(err) if isinstance(err, OperationalError) else str(err)

        self.writer.submit(self.ender.store_end, a, end, what=f"the end of trial {trial_id}", on_retry=refused)

    # -- the database writer thread (server/durable.py: retried while the database refuses) ---------------
    def _store_event(self, trial_id: int, ev: EventMessage) -> None:
        with Session(self.engine) as s:
            s.add(TrialEvent.of_message(trial_id, ev))
            s.commit()

    # -- shutdown -----------------------------------------------------------------------------------------
    def shutdown(self, within_s: float = SHUTDOWN_WITHIN_S) -> None:
        """Stop the running trial (stored as interrupted, data analysed) and the writer thread, within
        ``within_s`` in all (SIGTERM, `docker stop`: 10 s): what the database has not taken by then is
        recovered from the track at the next start (a completed trial as completed)."""
        deadline = time.monotonic() + within_s
        self.stopping = True
        active = self.active
        if active is not None:
            if active.ended is None:
                active.command(Stop("the service was shut down"))
            active.finished.wait(max(0.0, min(WAIT_FOR_END_S, deadline - time.monotonic())))
        if not self.writer.shutdown(max(0.1, deadline - time.monotonic())):
            log.warning("the database did not answer at shutdown: %d writes not stored (a running trial's "
                        "end is recovered from its track at the next start)", self.writer.pending)


__all__ = ["TankService"]
