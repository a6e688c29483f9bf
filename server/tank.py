"""The tank controller inside the service: one trial at a time, paced, streamed and stored.

A trial runs in its own worker process (server/worker.py: controller.pacing.PacedRunner stepping
controller.loop's TrialRun), so the control loop never waits for the service's GIL. The worker sends
telemetry, trace points and events over a pipe; one reader thread here hops them onto the event loop
with ``loop.call_soon_threadsafe`` (to the hub, docs/service.md) and hands database writes to one writer
thread. So neither a slow WebSocket client nor a slow request can delay a control step.

- tank ``sim``: the simulated tank; the simulated experimenter acknowledges the prompts by itself.
- tank ``sim-manual``: the simulated tank, but prompts wait for POST /api/trials/{id}/events, as on a
  real tank.
- tank ``real``: the real tank (controller.hardware.real_trial: camera, tracker, UDP robot link), in real
  time; prompts wait for the API. The camera is opened by each trial's worker; a camera that does not
  open refuses the start (409, the trial stays queued).

When a trial ends its status, end reason and summary (docs/method.md §8) are stored with the track's path. At start
(:meth:`TankService.recover`) a trial left ``running`` by a crash is marked ``interrupted``; its track
(flushed every second while it ran) is read and analysed, and events missing from the database are
taken from it.
"""

from __future__ import annotations

import logging
import math
import multiprocessing
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from sqlmodel import Session, select

from controller.config import TanksideConfig, config_from_dict, config_to_dict
from controller.experimenter import PROMPTS
from controller.geometry import Tank, milling_centre
from controller.record import PHASE_NAMES, STAGE_NAMES, Event
from server.db import data_version
from server.experiment_results import with_trial_values
from server.live import TelemetryHub, finite
from server.models import Experiment, Fish, Trial, TrialEvent, utcnow
from server.scheduling import Conflict, NotFound
from server.settings import TRACKS_DIR_NAME, ServiceConfig
from server.views import trial_public

log = logging.getLogger("tankside.tank")

TRACE_INTERVAL_S = 0.2  # the trace of a trial: at most 5 Hz of trial time
WAIT_FOR_END_S = 30.0  # a stop/abort request waits this long for the trial to be stored
WAIT_FOR_WORKER_S = 60.0  # a start waits this long for the worker to have built the trial
TRACK_BUSY_RETRY_S = 5.0  # at start-up, a worker of the crashed service may still be closing its track
# Modules the fork server imports once, so that each trial's worker starts in milliseconds.
WORKER_PRELOAD = ["controller.loop", "controller.pacing", "controller.sim.world", "controller.behaviour",
                  "controller.tracks", "controller.analysis.summary", "controller.hardware.trial", "server.worker"]
try:
    _mp = multiprocessing.get_context("forkserver")
    _mp.set_forkserver_preload(WORKER_PRELOAD)
except ValueError:  # no fork server on this platform (Windows): each trial's worker imports by itself
    _mp = multiprocessing.get_context("spawn")


def json_safe(v):
    """Summaries as JSON: numpy scalars and arrays to Python, NaN and infinities to None."""
    if isinstance(v, dict):
        return {str(k): json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [json_safe(x) for x in v]
    if hasattr(v, "tolist"):  # numpy scalar or array
        return json_safe(v.tolist())
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    return v


def geometry(cfg: TanksideConfig) -> dict:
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


def trial_config(base: TanksideConfig, exp: Experiment) -> TanksideConfig:
    """The controller configuration of one trial: the service's, with the experiment's duration."""
    d = config_to_dict(base)
    d["protocol"]["trial_duration_s"] = exp.trial_duration_s
    return config_from_dict(d)


def analyse_track(path: Path, cfg: TanksideConfig, retry_s: float = 0.0) -> tuple[dict | None, list[Event], str | None]:
    """(summary, events, problem) of a track file; summary None and a one-line problem if unreadable.
    ``retry_s``: keep trying this long (a file still open for writing by another process)."""
    from controller.analysis.summary import summarise
    from controller.tracks import TrackError, read_track

    import time

    deadline = time.monotonic() + retry_s
    while True:
        try:
            track = read_track(path)
            break
        except (TrackError, OSError) as err:
            if time.monotonic() >= deadline:
                return None, [], f"the track could not be read: {err}"
            time.sleep(0.2)
    try:
        return json_safe(summarise(track, cfg)), list(track.events), None
    except Exception as err:  # noqa: BLE001 - a summary that fails must not stop recovery
        return None, list(track.events), f"the track could not be analysed: {err}"


def trace_from_track(path: Path, max_hz: float = 1.0 / TRACE_INTERVAL_S) -> dict:
    """The recorded traces of a trial (for the trial page), downsampled to at most ``max_hz``."""
    import numpy as np

    from controller.tracks import read_track

    track = read_track(path)
    every = max(1, int(math.ceil(track.frequency_hz / max_hz - 1e-9)))
    ts = track.tankside or {}
    n = track.n_steps
    idx = np.arange(0, n, every)
    if n and idx[-1] != n - 1:  # always end with the last sample (the trial's end)
        idx = np.append(idx, n - 1)

    def arr(name):
        a = ts.get(name)
        return [finite(x) for x in np.asarray(a, dtype=float)[idx]] if a is not None else [None] * len(idx)

    def codes(name, names):
        a = ts.get(name)
        if a is None:
            return [None] * len(idx)
        return [names[int(c)] if 0 <= int(c) < len(names) else None for c in np.asarray(a)[idx]]

    def xy(ent):
        if ent is None:
            return [None] * len(idx)
        pos = np.asarray(ent.positions, dtype=float)[idx]
        return [None if not np.all(np.isfinite(p)) else [round(float(p[0]), 2), round(float(p[1]), 2)] for p in pos]

    t = arr("t_s") if "t_s" in ts else [finite(i * track.dt_s) for i in idx]
    return {
        "t_s": t,
        "trial_time_s": arr("trial_time_s"),
        "stage": codes("stage", STAGE_NAMES),
        "phase": codes("phase", PHASE_NAMES),
        "carefulness": arr("carefulness"),
        "avoidance_score": arr("avoidance_score"),
        "follow_score": arr("follow_score"),
        "fish_xy": xy(track.fish[0] if track.fish else None),
        "robot_xy": xy(track.robot),
    }


def _start_fork_server() -> None:
    """Start the fork server (it imports the controller once) before the first trial needs it."""
    if _mp.get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    try:
        forkserver.ensure_running()
    except Exception:  # noqa: BLE001 - the first trial will start it, just more slowly
        log.exception("the fork server did not start")


@dataclass
class ActiveTrial:
    """The running trial as the service sees it: its worker process and what the worker reported."""

    trial_id: int
    mode: str
    track_path: Path
    cfg: TanksideConfig
    proc: object = None
    conn: object = None
    pending_prompts: list[str] = field(default_factory=list)
    t_s: float = 0.0
    step_durations_s: list[float] = field(default_factory=list)
    finished: threading.Event = field(default_factory=threading.Event)
    send_lock: threading.Lock = field(default_factory=threading.Lock)

    def command(self, *cmd) -> None:
        with self.send_lock:
            try:
                self.conn.send(cmd)
            except (BrokenPipeError, OSError):
                pass  # the worker has ended already


class TankService:
    """Runs trials on the tank, one at a time. Thread-safe: start/stop/acknowledge come from request
    threads, the worker's messages from the reader thread; the hub is touched only on the event loop."""

    def __init__(self, settings: ServiceConfig, engine, hub: TelemetryHub, cfg: TanksideConfig, loop) -> None:
        self.settings = settings
        self.engine = engine
        self.hub = hub
        self.cfg = cfg
        self.loop = loop
        self.data_dir = Path(settings.data_dir)
        self.manual = settings.tank != "sim"
        self.speed = 1.0 if settings.tank == "real" else settings.sim_speed  # the real tank: real time
        self.geometry = geometry(cfg)
        self.viewer_url: str | None = None
        self.active: ActiveTrial | None = None
        self.last_trial_id: int | None = None
        self.stopping = False
        self._live_trial: tuple | None = None  # ((trial id, data version), trial dict)
        self.last_steps: list[float] = []  # compute time of each control step of the last trial (s)
        self._lock = threading.Lock()
        self._db = ThreadPoolExecutor(max_workers=1, thread_name_prefix="tankside-db")
        # telemetry: at most settings.telemetry_hz messages per second of wall time (0.9: timing jitter)
        self._min_publish_s = 0.9 / settings.telemetry_hz
        threading.Thread(target=_start_fork_server, daemon=True, name="tankside-forkserver").start()

    # -- helpers -------------------------------------------------------------------------------------
    def _to_loop(self, fn, *args) -> None:
        try:
            self.loop.call_soon_threadsafe(fn, *args)
        except RuntimeError:  # the loop has closed (service shutting down)
            pass

    def _publish_trial(self, session: Session, trial: Trial) -> dict:
        pub = trial_public(session, trial, self.data_dir).model_dump(mode="json")
        self._to_loop(self.hub.publish, {"type": "trial", "trial": pub})
        return pub

    # -- start-up -------------------------------------------------------------------------------------
    def recover(self) -> list[int]:
        """Mark trials left running (the service died) as interrupted; keep and analyse their tracks."""
        done = []
        with Session(self.engine) as s:
            for trial in s.exec(select(Trial).where(Trial.status == "running")).all():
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
    def _merge_events(s: Session, trial_id: int, events: list[Event]) -> None:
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
            if self.active is not None:
                raise Conflict(
                    f"trial {self.active.trial_id} is running; stop or abort it before starting another"
                )
            with Session(self.engine) as s:
                trial = s.get(Trial, trial_id)
                if trial is None:
                    raise NotFound(f"trial {trial_id} not found")
                if trial.status != "queued":
                    raise Conflict(f"trial {trial_id} is {trial.status}; only a queued trial can be started")
                other = s.exec(select(Trial).where(Trial.status == "running")).first()
                if other is not None:
                    raise Conflict(f"trial {other.id} is running; stop or abort it before starting another")
                exp = s.get(Experiment, trial.experiment_id)
                fish = s.get(Fish, trial.fish_id)
                cfg = with_trial_values(trial_config(self.cfg, exp), trial)  # a pre-trial's reference, if any
                rel = f"{TRACKS_DIR_NAME}/trial-{trial.id:05d}-{trial.mode}.hdf5"
                path = self.data_dir / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                if path.exists():  # left by a start that failed before it was stored
                    path.unlink()
                active = ActiveTrial(trial_id=trial.id, mode=trial.mode, track_path=path, cfg=cfg)
                self._spawn_or_conflict(active, {
                    "cfg": config_to_dict(cfg), "mode": trial.mode, "seed": trial.seed,
                    "track_path": str(path), "manual": self.manual, "speed": self.speed,
                    "min_publish_s": self._min_publish_s, "trial_id": trial.id,
                    "attrs": {"trial_id": trial.id, "experiment": exp.name, "fish_tag": fish.tag,
                              "tank": self.settings.tank},
                    "real": self._real_tank_job(),
                })
                try:
                    trial.status = "running"
                    trial.started_at = utcnow()
                    trial.track_file = rel
                    s.add(trial)
                    s.commit()
                    s.refresh(trial)
                except Exception:
                    active.command("abort", "the trial could not be stored as running")
                    raise
                self.active = active
                self.last_trial_id = trial.id
                self.last_steps = active.step_durations_s
                self._to_loop(self.hub.reset_trace)
                threading.Thread(target=self._read_worker, args=(active,), daemon=True,
                                 name=f"tankside-reader-{trial.id}").start()
                self._publish_trial(s, trial)

    def _real_tank_job(self) -> dict | None:
        """The real tank's set-up for the worker (controller.hardware.real_trial), None on a simulated tank."""
        st = self.settings
        if st.tank != "real":
            return None
        return {"camera": st.camera, "tank_corners": st.tank_corners, "robot_udp": st.robot_udp,
                "background": None if st.background is None else str(Path(st.background).resolve())}

    def _spawn_or_conflict(self, active: ActiveTrial, job: dict) -> None:
        """_spawn; a trial that could not be built (a camera that does not open ...) is a Conflict (409)
        naming the reason, and the trial stays queued."""
        try:
            self._spawn(active, job)
        except RuntimeError as err:
            raise Conflict(str(err)) from None

    def _spawn(self, active: ActiveTrial, job: dict) -> None:
        """Start the trial's worker and wait until it has built the trial (or failed to)."""
        from server.worker import run_trial_worker

        parent, child = _mp.Pipe()
        proc = _mp.Process(target=run_trial_worker, args=(child, job), name=f"tankside-trial-{job['trial_id']}",
                           daemon=True)
        proc.start()
        child.close()
        if not parent.poll(WAIT_FOR_WORKER_S):
            proc.kill()
            raise RuntimeError(f"the trial worker did not start within {WAIT_FOR_WORKER_S:.0f} s")
        try:
            msg = parent.recv()
        except EOFError:
            proc.join(5)
            raise RuntimeError(f"the trial worker died while starting (exit code {proc.exitcode})") from None
        if msg[0] == "error":
            proc.join(5)
            raise RuntimeError("the trial could not be built: " + msg[1].strip().splitlines()[-1])
        active.proc, active.conn = proc, parent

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
                active.command("abort", "aborted by the experimenter")
            else:
                active.command("stop", "stopped by the experimenter")
        active.finished.wait(WAIT_FOR_END_S)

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
        pending = list(active.pending_prompts)
        if kind not in pending:
            raise Conflict(f"no {kind} prompt is pending (pending: {', '.join(pending) or 'none'})")
        active.command("ack", kind)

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
        finish = None
        while True:
            try:
                msg = a.conn.recv()
            except (EOFError, OSError):
                break
            kind = msg[0]
            if kind == "tel":
                a.t_s = msg[1]["t_s"]
                to_loop(hub.publish_telemetry, msg[1])
            elif kind == "trace":
                to_loop(hub.add_trace_point, msg[1])
            elif kind == "event":
                _, t_s, type_, text, pending = msg
                a.pending_prompts = pending
                self._db.submit(self._store_event, trial_id, t_s, type_, text)
                to_loop(hub.publish, {"type": "event", "trial_id": trial_id,
                                      "event": {"t_s": round(t_s, 4), "type": type_, "text": text}})
                if type_ == "prompt":
                    k = text.split(":", 1)[0].strip()
                    to_loop(hub.publish, {"type": "prompt", "trial_id": trial_id, "kind": k,
                                          "text": PROMPTS.get(k, text)})
            elif kind == "steps":
                a.step_durations_s.extend(msg[1])
            elif kind == "finish":
                finish = msg[1:]
                break
        a.conn.close()
        a.proc.join(10)
        if finish is None:
            finish = (None, "failed", None, f"the trial worker ended unexpectedly (exit code {a.proc.exitcode})")
        self._db.submit(self._finish, a, *finish)

    # -- the database writer thread --------------------------------------------------------------------
    def _store_event(self, trial_id: int, t_s: float, type_: str, text: str) -> None:
        try:
            with Session(self.engine) as s:
                s.add(TrialEvent(trial_id=trial_id, t_s=round(t_s, 4), type=type_, text=text[:2000]))
                s.commit()
        except Exception:
            log.exception("could not store an event of trial %d", trial_id)

    def _finish(self, a: ActiveTrial, summary: dict | None, status: str, reason: str | None,
                error: str | None) -> None:
        try:
            if status == "failed":
                last = (error or "unknown error").strip().splitlines()[-1]
                status, reason = "interrupted", f"the controller failed: {last}"
            elif self.stopping and status in ("stopped", "aborted"):
                status, reason = "interrupted", "interrupted: the service was shut down during the trial"
            if status == "interrupted" and summary is None:
                summary, _, problem = analyse_track(a.track_path, a.cfg)
                if problem:
                    reason = f"{reason}; {problem}"
            with Session(self.engine) as s:
                trial = s.get(Trial, a.trial_id)
                trial.status = status
                trial.ended_at = utcnow()
                trial.end_reason = (reason or status)[:500]
                trial.summary = json_safe(summary) if summary is not None else None
                s.add(trial)
                s.commit()
                s.refresh(trial)
                with self._lock:
                    if self.active is a:
                        self.active = None
                self._publish_trial(s, trial)
        except Exception:
            log.exception("could not store the end of trial %d", a.trial_id)
            with self._lock:
                if self.active is a:
                    self.active = None
        finally:
            a.finished.set()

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
        pending = [] if active is None else [{"kind": k, "text": PROMPTS.get(k, k)}
                                             for k in list(active.pending_prompts)]
        return {
            "tank": self.settings.tank,
            "sim_speed": self.speed,
            "running": active is not None,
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
            active.command("stop", "the service was shut down")
            active.finished.wait(WAIT_FOR_END_S)
        self._db.shutdown(wait=True)


__all__ = ["TankService", "analyse_track", "geometry", "json_safe", "trace_from_track"]
