"""The tank controller inside the service: one trial at a time, paced, streamed and stored.

A trial runs in its own worker process (server/trial_process.py starts it, server/worker.py runs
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
track (flushed every second while it ran) is read and analysed (server/track_reading.py), and events
missing from the database are taken from it.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from sqlalchemy import update
from sqlmodel import Session, col, select

from controller.config import TanksideConfig
from controller.messages import (
    Abort,
    Acknowledge,
    CameraFrame,
    EmergencyStop,
    EndReason,
    Event,
    Finish,
    Prompt,
    StepDurations,
    Stop,
    TankHealth,
    Telemetry,
    TracePoint,
)
from controller.record import Event as LogEvent
from server.db import data_version
from server.durable import DurableWriter
from server.errors import Conflict, NotFound, Unavailable
from server.experiment_results import with_trial_values
from server.live import TelemetryHub
from server.models import Experiment, Fish, Trial, TrialEvent, utcnow
from server.settings import TRACKS_DIR_NAME, Settings
from server.track_reading import analyse_track
from server.trial_process import TrialNotBuilt, TrialProcess, start_fork_server_in_background
from server.views import trial_public
from server.vocabulary import tank_geometry
from server.tank_setup import TankSetup, setup_sim_camera
from server.worker import RealTank, TrialJob

log = logging.getLogger("tankside.tank")

WAIT_FOR_END_S = 30.0  # a stop/abort request waits this long for the trial to be stored
WAIT_WHILE_REFUSED_S = 3.0  # ... but only this long once the database refuses to store its end
WAIT_FOR_ABORT_S = 10.0  # a worker that has not ended this long after an abort is killed
TRACK_BUSY_RETRY_S = 5.0  # at start-up, a worker of the crashed service may still be closing its track


def trial_config(base: TanksideConfig, exp: Experiment) -> TanksideConfig:
    """The controller configuration of one trial: the service's, with the experiment's duration."""
    return base.with_trial_duration(exp.trial_duration_s)


@dataclass
class ActiveTrial:
    """The running trial as the service sees it: its worker process and what the worker reported."""

    trial_id: int
    mode: str
    track_path: Path
    cfg: TanksideConfig
    process: TrialProcess | None = None
    pending_prompts: list[Prompt] = field(default_factory=list)
    t_s: float = 0.0
    step_durations_s: list[float] = field(default_factory=list)
    step_late_s: list[float] = field(default_factory=list)  # how late each step started (s)
    # the worker's Finish once it has ended; the end is then stored by the durable writer (retried)
    ended: Finish | None = None
    worker_done: threading.Event = field(default_factory=threading.Event)
    abort_requested: bool = False  # an abort that came after the worker had ended: stored as aborted
    store_refused: str | None = None  # why the database refused the end so far (None: not refused)
    finished: threading.Event = field(default_factory=threading.Event)  # the end is stored

    def command(self, cmd) -> None:
        self.process.command(cmd)

    @property
    def end_pending(self) -> bool:
        """The worker has ended but its end is not stored yet (the database refused it so far)."""
        return self.ended is not None and not self.finished.is_set()


class TankService:
    """Runs trials on the tank, one at a time. Thread-safe: start/stop/acknowledge come from request
    threads, the worker's messages from the reader thread; the hub is touched only on the event loop."""

    def __init__(self, settings: Settings, engine, hub: TelemetryHub, cfg: TanksideConfig, loop,
                 setup: TankSetup | None = None) -> None:
        self.settings = settings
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
        self._live_trial: tuple | None = None  # ((trial id, data version), trial dict)
        self.last_steps: list[float] = []  # compute time of each control step of the last trial (s)
        self.last_late: list[float] = []  # how late each of its steps started (s)
        self._lock = threading.Lock()
        # events, trial ends (and the audit log, server/audit.py): in order, retried until stored
        self.writer = DurableWriter("tankside-db")
        # telemetry: at most settings.telemetry_hz messages per second of wall time (0.9: timing jitter)
        self._min_publish_s = 0.9 / settings.telemetry_hz
        start_fork_server_in_background()

    def configure(self, setup: TankSetup, cfg: TanksideConfig) -> None:
        """The tank's set-up and configuration (at start, or edited between trials: server/tanks.py)."""
        self.setup = setup
        self.name = setup.name
        self.kind = setup.kind
        self.cfg = cfg
        self.manual = setup.kind != "sim"
        self.speed = 1.0 if setup.kind == "real" else setup.sim_speed  # the real tank: real time
        self.geometry = tank_geometry(cfg)

    # -- helpers -------------------------------------------------------------------------------------
    def _to_loop(self, fn, *args) -> None:
        try:
            self.loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:  # the loop has closed (service shutting down)
            pass

    def _publish_trial(self, session: Session, trial: Trial) -> dict:
        pub = trial_public(session, trial, self.data_dir).model_dump(mode="json")
        self._to_loop(self.hub.publish_trial, pub)
        return pub

    # -- start-up -------------------------------------------------------------------------------------
    def recover(self, tanks: list[str] | None = None) -> list[int]:
        """Mark trials left running (the service died) on this tank (or on ``tanks``) as interrupted;
        keep and analyse their tracks."""
        done = []
        names = tanks or [self.name]
        with Session(self.engine) as s:
            for trial in s.exec(select(Trial).where(Trial.status == "running", col(Trial.tank).in_(names))).all():
                exp = s.get(Experiment, trial.experiment_id)
                reason = "interrupted: the service stopped while the trial was running"
                if trial.track_file:
                    path = self.data_dir / trial.track_file
                    summary, events, problem = analyse_track(path, trial_config(self.cfg, exp), TRACK_BUSY_RETRY_S)
                    trial.summary = summary
                    if problem:
                        reason += f"; {problem}"
                    self._merge_events(s, trial.id, events)
                trial.status = "interrupted"
                trial.ended_at = utcnow()
                trial.end_reason = reason
                s.add(trial)
                s.add(TrialEvent(trial_id=trial.id, type="note", text=reason, source="service"))
                done.append(trial.id)
            s.commit()
        for tid in done:
            log.warning("trial %d was running when the service stopped; marked interrupted", tid)
        return done

    @staticmethod
    def _merge_events(s: Session, trial_id: int, events: list[LogEvent]) -> None:
        """Add the track's events that the database does not have yet (lost in the crash)."""
        have = {(round(e.t_s or 0.0, 3), e.type, e.text)
                for e in s.exec(select(TrialEvent).where(TrialEvent.trial_id == trial_id))}
        for ev in events:
            key = (round(float(ev.t_s), 3), ev.type, ev.text)
            if key not in have:
                s.add(TrialEvent(trial_id=trial_id, t_s=float(ev.t_s), type=ev.type, text=ev.text,
                                 source="track"))

    # -- requests (request threads) ---------------------------------------------------------------------
    def start(self, trial_id: int) -> None:
        with self._lock:
            if self.stopping:
                raise Conflict("the service is shutting down")
            if self.active is not None and self.active.end_pending:
                raise Conflict(
                    f"trial {self.active.trial_id} has ended on tank {self.name}, but its end is not stored yet "
                    f"({self.active.store_refused or 'the database has not answered'}); it is stored as soon as "
                    "the database answers, then the tank takes the next trial")
            if self.active is not None:
                raise Conflict(
                    f"trial {self.active.trial_id} is running on tank {self.name}; stop or abort it before "
                    "starting another there (or start this one on another tank)"
                )
            with Session(self.engine) as s:
                trial = s.get(Trial, trial_id)
                if trial is None:
                    raise NotFound(f"trial {trial_id} not found")
                if trial.status != "queued":
                    raise Conflict(f"trial {trial_id} is {trial.status}; only a queued trial can be started")
                other = s.exec(select(Trial).where(Trial.status == "running", Trial.tank == self.name)).first()
                if other is not None:
                    raise Conflict(f"trial {other.id} is running on tank {self.name}; stop or abort it before "
                                   "starting another there")
                exp = s.get(Experiment, trial.experiment_id)
                fish = s.get(Fish, trial.fish_id)
                cfg = with_trial_values(trial_config(self.cfg, exp), trial)  # a pre-trial's reference, if any
                rel = f"{TRACKS_DIR_NAME}/trial-{trial.id:05d}-{trial.mode}.hdf5"
                self._claim(s, trial, rel, self.name)
                path = self.data_dir / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                if path.exists():  # left by a start that failed before it was stored
                    path.unlink()
                active = ActiveTrial(trial_id=trial.id, mode=trial.mode, track_path=path, cfg=cfg)
                job = TrialJob(
                    trial_id=trial.id, cfg=cfg, mode=trial.mode, seed=trial.seed, track_path=str(path),
                    manual=self.manual, speed=self.speed, min_publish_s=self._min_publish_s,
                    attrs={"trial_id": trial.id, "experiment": exp.name, "fish_tag": fish.tag,
                           "tank": self.kind, "tank_name": self.name},
                    real=self._real_tank(), sim_camera=setup_sim_camera(self.setup),
                    camera_fps=self.settings.camera_fps,
                )
                try:
                    active.process = TrialProcess.start(job)
                except BaseException as err:  # a camera that does not open ...: 409, the trial stays queued
                    self._unclaim(s, trial.id)
                    if isinstance(err, TrialNotBuilt):
                        raise Conflict(str(err)) from None
                    raise
                self.active = active
                self.health = self.camera = None  # the new trial's come with its first messages
                self.last_trial_id = trial.id
                self.last_steps = active.step_durations_s
                self.last_late = active.step_late_s
                self._to_loop(self.hub.reset_trace)
                threading.Thread(target=self._read_worker, args=(active,), daemon=True,
                                 name=f"tankside-reader-{trial.id}").start()
                self._publish_trial(s, trial)

    @staticmethod
    def _claim(s: Session, trial: Trial, rel: str, tank: str) -> None:
        """Store the trial as running before its worker starts, by one conditional UPDATE (queued ->
        running): of two requests, or two services on one database, starting it at the same moment
        exactly one changes the row; the other gets 409 and starts nothing."""
        claimed = s.execute(update(Trial).where(Trial.id == trial.id, Trial.status == "queued")
                            .values(status="running", started_at=utcnow(), track_file=rel, tank=tank)).rowcount
        if claimed != 1:
            s.rollback()
            raise Conflict(f"trial {trial.id} is running already: another request or service started it")
        s.commit()  # uq_trial_one_running: IntegrityError (409) if another trial runs on the tank meanwhile
        s.refresh(trial)

    @staticmethod
    def _unclaim(s: Session, trial_id: int) -> None:
        """The worker did not start: the trial goes back to the queue."""
        s.rollback()
        s.execute(update(Trial).where(Trial.id == trial_id, Trial.status == "running")
                  .values(status="queued", started_at=None, track_file=None))
        s.commit()

    def _real_tank(self) -> RealTank | None:
        """The real tank's set-up for the worker, None on a simulated tank."""
        st = self.setup
        if st.kind != "real":
            return None
        return RealTank(camera=st.camera, tank_corners=st.corners, robot_udp=st.robot_udp,
                        background=None if st.background is None else str(Path(st.background).resolve()))

    def emergency_stop(self) -> dict:
        """Hold the robot at once and end the running trial as stopped (waits until its end is stored).

        On a real tank the service also sends "stop and hold" to the robot's address itself, so the
        robot holds whether or not a trial runs and however busy the worker is."""
        reason = "emergency stop: the robot holds still"
        sent = self._send_hold() if self.kind == "real" else False
        active = self.active
        if active is None or active.ended is not None:
            return {"tank": self.name, "trial_id": None, "robot_hold_sent": sent}
        active.command(EmergencyStop(reason))
        self._wait_for_end(active)
        return {"tank": self.name, "trial_id": active.trial_id, "robot_hold_sent": True}

    def _send_hold(self) -> bool:
        from controller.hardware.robot_udp import UdpRobotLink

        if not self.setup.robot_udp:
            return False
        try:
            link = UdpRobotLink(self.setup.robot_udp, self.cfg)
        except (OSError, ValueError) as err:
            log.warning("emergency stop of tank %s: the robot's address did not resolve (%s)", self.name, err)
            return False
        link.close()  # closing sends one "hold still" (target null, speed 0)
        return link.sent > 0

    def stop(self, trial_id: int, *, abort: bool = False) -> None:
        """End the running trial early (stop: data kept and analysed; abort: does not count).

        Aborting a queued trial takes it off the queue (and frees its fish). Waits until stored.
        """
        with self._lock:
            active = self.active
            if active is None or active.trial_id != trial_id:
                with Session(self.engine) as s:
                    trial = s.get(Trial, trial_id)
                    if trial is None:
                        raise NotFound(f"trial {trial_id} not found")
                    if abort and trial.status == "queued":
                        trial.status = "aborted"
                        trial.ended_at = utcnow()
                        trial.end_reason = "aborted before it started"
                        s.add(trial)
                        s.add(TrialEvent(trial_id=trial.id, type="note", text=trial.end_reason, source="api"))
                        s.commit()
                        s.refresh(trial)
                        self._publish_trial(s, trial)
                        return
                    what = "a queued or running" if abort else "a running"
                    raise Conflict(f"trial {trial_id} is {trial.status}; only {what} trial can be "
                                   f"{'aborted' if abort else 'stopped'}")
            if abort:
                active.abort_requested = True  # also if the worker has ended already: stored as aborted
                active.command(Abort("aborted by the experimenter"))
            else:
                active.command(Stop("stopped by the experimenter"))
        if abort and not active.worker_done.wait(WAIT_FOR_ABORT_S):
            log.warning("the worker of trial %d did not end after the abort; killing it", trial_id)
            active.process.kill()  # its reader then stores the end from the track (abort always works)
        self._wait_for_end(active)

    def _wait_for_end(self, a: ActiveTrial) -> None:
        """Wait until the trial's end is stored; 503 (retryable) if the database keeps refusing it."""
        deadline = time.monotonic() + WAIT_FOR_END_S
        refused_at = None
        while not a.finished.wait(0.1):
            now = time.monotonic()
            if a.store_refused is None and self.writer.failing:  # writes queued before the end are refused
                a.store_refused = self._refusal(self.writer.last_error)
            if a.store_refused is not None:
                refused_at = refused_at or now
                if now - refused_at >= WAIT_WHILE_REFUSED_S:
                    break
            if now >= deadline:
                break
        if a.finished.is_set():
            return
        if a.ended is not None:
            raise Unavailable(
                f"trial {a.trial_id} has ended, but {a.store_refused or 'the database has not answered yet'}: "
                "its end is kept and stored as soon as the database answers (GET the trial to see it; "
                "an abort still works meanwhile)")
        raise Unavailable(f"trial {a.trial_id} has not ended within {WAIT_FOR_END_S:.0f} s; retry the request")

    @staticmethod
    def _refusal(error: str | None) -> str:
        from server.errors import describe_database_error

        return describe_database_error(error or "")

    def acknowledge(self, trial_id: int, kind: str) -> None:
        active = self.active
        if active is None or active.trial_id != trial_id:
            self._require_trial(trial_id)
            raise Conflict(f"trial {trial_id} is not running; acknowledgements are for the running trial")
        if not self.manual:
            raise Conflict(
                "on the simulated tank ('sim') the simulated experimenter acknowledges the prompts; "
                "run the service with --tank sim-manual (or real) to acknowledge them through the API"
            )
        pending = [p.kind for p in list(active.pending_prompts)]
        if kind not in pending:
            raise Conflict(f"no {kind} prompt is pending (pending: {', '.join(pending) or 'none'})")
        active.command(Acknowledge(kind))

    def note_time_s(self, trial_id: int) -> float | None:
        """The track time of a note added now (None if the trial is not running)."""
        active = self.active
        if active is not None and active.trial_id == trial_id:
            return round(active.t_s, 4)
        return None

    def _require_trial(self, trial_id: int) -> None:
        with Session(self.engine) as s:
            if s.get(Trial, trial_id) is None:
                raise NotFound(f"trial {trial_id} not found")

    # -- the worker's messages (the reader thread) -------------------------------------------------------
    def _read_worker(self, a: ActiveTrial) -> None:
        hub, to_loop, trial_id = self.hub, self._to_loop, a.trial_id
        finish: Finish | None = None
        for msg in a.process.messages():
            match msg:
                case Telemetry():
                    a.t_s = msg.t_s
                    to_loop(hub.publish_telemetry, msg)
                case TracePoint():
                    to_loop(hub.add_trace_point, msg)
                case Event():
                    if msg.type == "ack":
                        a.pending_prompts = [p for p in a.pending_prompts if p.kind != msg.prompt]
                    self.writer.submit(self._store_event, trial_id, msg, what=f"an event of trial {trial_id}")
                    to_loop(hub.publish_event, trial_id, msg)
                case Prompt():
                    a.pending_prompts = [*a.pending_prompts, msg]
                    to_loop(hub.publish_prompt, trial_id, msg)
                case StepDurations():
                    a.step_durations_s.extend(msg.durations_s)
                    a.step_late_s.extend(msg.late_s)
                case TankHealth():
                    health = msg.to_json(self.name)
                    self.health = health
                    to_loop(hub.publish, health)
                case CameraFrame():
                    self.camera = msg
                case Finish():
                    finish = msg
        end = self._end_of(a, finish)
        a.ended = finish
        a.worker_done.set()

        def refused(err) -> None:
            from sqlalchemy.exc import OperationalError

            from server.errors import database_problem

            a.store_refused = database_problem(err) if isinstance(err, OperationalError) else str(err)

        self.writer.submit(self._finish, a, end, what=f"the end of trial {trial_id}", on_retry=refused)

    def _end_of(self, a: ActiveTrial, finish: Finish) -> tuple[str, str, dict | None, list[LogEvent]]:
        """(status, reason, summary, the track's events) of an ended worker, before anything is stored."""
        summary, status, reason = finish.summary, str(finish.reason), finish.detail
        if finish.reason == EndReason.FAILED:
            last = (finish.error or "unknown error").strip().splitlines()[-1]
            status, reason = "interrupted", f"the controller failed: {last}"
        elif self.stopping and finish.reason in (EndReason.STOPPED, EndReason.ABORTED):
            status, reason = "interrupted", "interrupted: the service was shut down during the trial"
        events: list[LogEvent] = []
        if status == "interrupted" and summary is None:
            analysed, events, problem = analyse_track(a.track_path, a.cfg)
            summary = summary if summary is not None else analysed
            if problem:
                reason = f"{reason}; {problem}"
        else:
            events = self._track_events(a.track_path)
        return status, reason, summary, events

    @staticmethod
    def _track_events(path: Path) -> list[LogEvent]:
        """The events the track file recorded (to fill in any the database missed)."""
        from controller.tracks import TrackError, read_track

        try:
            return list(read_track(path).events)
        except (TrackError, OSError):
            return []

    # -- the database writer thread (server/durable.py: retried while the database refuses) ---------------
    def _store_event(self, trial_id: int, ev: Event) -> None:
        with Session(self.engine) as s:
            s.add(TrialEvent(trial_id=trial_id, t_s=ev.t_s, type=ev.type, text=ev.text[:2000]))
            s.commit()

    def _finish(self, a: ActiveTrial, end: tuple[str, str, dict | None, list[LogEvent]]) -> None:
        """Store the trial's end with the events the database lacks; raises while the database refuses
        (the writer retries). An abort that arrived meanwhile makes it aborted."""
        status, reason, summary, events = end
        if a.abort_requested and status in ("completed", "stopped"):
            status, reason = "aborted", "aborted by the experimenter"
        with Session(self.engine) as s:
            trial = s.get(Trial, a.trial_id)
            if trial.status == "running":  # (not if stored already by an earlier attempt)
                trial.status = status
                trial.ended_at = utcnow()
                trial.end_reason = (reason or status)[:500]
                trial.summary = summary  # JSON-safe (the worker's Finish, or analyse_track)
                s.add(trial)
                self._merge_events(s, trial.id, events)
            s.commit()
            s.refresh(trial)
            with self._lock:
                if self.active is a:
                    self.active = None
            a.finished.set()
            self._publish_trial(s, trial)

    # -- the live state ----------------------------------------------------------------------------------
    def live_state(self) -> dict:
        active = self.active
        trial_id = active.trial_id if active is not None else self.last_trial_id
        trial = None
        if trial_id is not None:
            version = data_version.value
            cached = self._live_trial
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
        cam = self.camera
        return {
            "tank": self.kind,
            "tank_name": self.name,
            "health": self.health,
            "camera": None if cam is None else {"width_px": cam.width_px, "height_px": cam.height_px,
                                                "scale": cam.scale, "t_s": cam.t_s},
            "calibration": self.setup.calibration_json(self.cfg),
            "sim_speed": self.speed,
            "running": active is not None and active.ended is None,
            "end_pending": active is not None and active.end_pending,  # ended; its end not stored yet
            "trial": trial,
            "stage": last["stage"] if last else None,
            "last": last,
            "trace": self.hub.trace_copy(),
            "pending_prompts": pending,
            "geometry": self.geometry,
            "viewer_url": self.viewer_url,
            "clients": [{"queued": c.queue.qsize(), "dropped": c.dropped} for c in list(self.hub.clients)],
        }

    def trace(self, trial_id: int) -> dict | None:
        """The running trial's trace from memory (None if ``trial_id`` is not running)."""
        active = self.active
        if active is not None and active.trial_id == trial_id:
            return self.hub.trace_copy()
        return None

    # -- shutdown -----------------------------------------------------------------------------------------
    def shutdown(self) -> None:
        """Stop the running trial (stored as interrupted, data analysed) and the writer thread."""
        self.stopping = True
        active = self.active
        if active is not None:
            active.command(Stop("the service was shut down"))
            active.finished.wait(WAIT_FOR_END_S)
        if not self.writer.shutdown(WAIT_FOR_END_S):
            log.warning("the database did not answer at shutdown: %d writes not stored (a running trial's "
                        "end is recovered from its track at the next start)", self.writer.pending)


__all__ = ["ActiveTrial", "TankService", "trial_config"]
