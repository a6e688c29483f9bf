"""A trial's end on a tank (a collaborator of TankService, server/tank/service.py): stop, abort and the emergency stop, the
worker's end turned into a status, end reason and summary, stored by the durable writer (retried while the
database refuses) with the events the database lacks from the track; and at start-up the trials a crash
left running, marked interrupted and analysed from their tracks (server/tank/track_reading.py).
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

from sqlmodel import Session, col, select

from controller.messages import Abort, EmergencyStop, EndReason, Finish, Stop
from controller.trial_log import Event as LogEvent
from controller.statuses import TrialStatus
from server.tank.active_trial import ActiveTrial
from server.errors import Conflict, NotFound, Unavailable
from server.models import Experiment, Trial, TrialEvent, utcnow
from server.scheduling import realign_queued_modes
from server.tank.real_end import store_real_end, with_real_end
from server.tank.start import trial_config
from server.tank.track_reading import analyse_track

log = logging.getLogger("tankside.tank")

WAIT_FOR_END_S = 30.0  # a stop/abort request waits this long for the trial to be stored
WAIT_WHILE_REFUSED_S = 3.0  # ... but only this long once the database refuses to store its end
WAIT_FOR_ABORT_S = 10.0  # a worker that has not ended this long after an abort is killed
TRACK_BUSY_RETRY_S = 5.0  # at start-up, a worker of the crashed service may still be closing its track


END_REASON_MAX = 500  # Trial.end_reason's column


def fit_reason(text: str, limit: int = END_REASON_MAX) -> str:
    """An end reason that fits its column: a longer one keeps its start and its end (where an error's
    message says why, e.g. "... error message = 'No space left on device' ...") around " … "."""
    if len(text) <= limit:
        return text
    head = (limit - 3) // 2
    return f"{text[:head]} … {text[len(text) - (limit - 3 - head):]}"


class TrialEnder:
    """A tank's end of a trial and its recovery: a collaborator of its TankService (``tank``: the running
    trial, the set-up, the lock, publishing), with the database, the data folder and the durable writer."""

    def __init__(self, tank, engine, data_dir: Path, writer) -> None:
        self.tank = tank
        self.engine = engine
        self.data_dir = Path(data_dir)
        self.writer = writer

    def recover(self, tanks: list[str] | None = None) -> list[int]:
        """Mark trials left running (the service died) on this tank (or on ``tanks``) as interrupted,
        or as completed when their track records the trial's end as completed; keep and analyse their
        tracks. Only under a free or expired lease (server/tank/leases.py)."""
        done = []
        names = tanks or [self.tank.name]
        leases = self.tank.leases
        with Session(self.engine) as s:
            for trial in s.exec(select(Trial).where(Trial.status == TrialStatus.RUNNING, col(Trial.tank).in_(names))).all():
                if leases is not None and not leases.may_recover(trial.tank):
                    log.info("trial %d runs on tank %s, driven by another service (its lease is held): "
                             "not recovered here", trial.id, trial.tank)
                    continue
                exp = s.get(Experiment, trial.experiment_id)
                reason = "interrupted: the service stopped while the trial was running"
                status = TrialStatus.INTERRUPTED
                if trial.track_file:
                    path = self.data_dir / trial.track_file
                    summary, events, problem = analyse_track(path, trial_config(self.tank.cfg, exp), TRACK_BUSY_RETRY_S)
                    if problem:
                        reason += f"; {problem}"
                    elif summary is not None and summary.get("status") == TrialStatus.COMPLETED:
                        # the track is the record: the trial ran to its end, only storing its end was lost
                        status, reason = TrialStatus.COMPLETED, ("completed (recovered from its track: the service stopped "
                                                       "before the database stored the end)")
                    if status == TrialStatus.INTERRUPTED:
                        summary, events = with_real_end(status, summary, events)
                        store_real_end(s, trial.id, status, reason, path)  # (before the merge: no twins)
                    trial.summary = summary
                    self._merge_events(s, trial.id, events)
                trial.status = status
                trial.ended_at = utcnow()
                trial.end_reason = reason
                s.add(trial)
                s.add(TrialEvent(trial_id=trial.id, type="note", text=reason, source="service"))
                done.append(trial.id)
            s.commit()
        for tid in done:
            log.warning("trial %d was running when the service stopped; recovered from its track", tid)
        return done

    @staticmethod
    def _merge_events(s: Session, trial_id: int, events: list[LogEvent]) -> None:
        """Add the track's events that the database does not have yet (lost in the crash)."""
        have = {(round(e.t_s or 0.0, 3), e.type, e.text)
                for e in s.exec(select(TrialEvent).where(TrialEvent.trial_id == trial_id))}
        for ev in events:
            key = (round(float(ev.t_s), 3), ev.type, ev.text)
            if key not in have:
                s.add(TrialEvent.of_message(trial_id, ev, source="track"))

    def stop(self, trial_id: int, *, abort: bool = False) -> None:
        """End the running trial early (stop: data kept and analysed; abort: does not count).

        Aborting a queued trial takes it off the queue (and frees its fish). Waits until stored.
        """
        forward = None
        with self.tank.lock:
            active = self.tank.active
            if active is None or active.trial_id != trial_id:
                with Session(self.engine) as s:
                    trial = s.get(Trial, trial_id)
                    if trial is None:
                        raise NotFound(f"trial {trial_id} not found")
                    if abort and trial.status == TrialStatus.QUEUED:
                        trial.status = TrialStatus.ABORTED
                        trial.ended_at = utcnow()
                        trial.end_reason = "aborted before it started"
                        s.add(trial)
                        s.add(TrialEvent(trial_id=trial.id, type="note", text=trial.end_reason, source="api"))
                        realigned = realign_queued_modes(s, trial.experiment_id)  # the alternation without it
                        realigned_ids = [t.id for t in realigned]
                        s.commit()
                        s.refresh(trial)
                        # taken off the queue: a queue change of the record (the modes of others may have changed)
                        self.tank.publish_trial(s, trial, "queue", realigned_ids)
                        return
                    holder = self._driver_elsewhere(trial)
                    if holder is not None:  # another service drives it: the stop goes there
                        forward = (trial.tank, "abort" if abort else "stop", trial.id, holder)
                    else:
                        what = "a queued or running" if abort else "a running"
                        raise Conflict(f"trial {trial_id} is {trial.status}; only {what} trial can be "
                                       f"{'aborted' if abort else 'stopped'}")
            if forward is None:
                self._refuse_repeat(active, abort)  # of simultaneous requests, one changes the trial
            if forward is None and abort:
                active.abort_requested = True  # also if the worker has ended already: stored as aborted
                active.command(Abort("aborted by the experimenter"))
            elif forward is None:
                active.stop_requested = True
                active.command(Stop("stopped by the experimenter"))
        if forward is not None:
            self.tank.leases.send(*forward)
            return
        if abort and not active.worker_done.wait(WAIT_FOR_ABORT_S):
            log.warning("the worker of trial %d did not end after the abort; killing it", trial_id)
            active.process.kill()  # its reader then stores the end from the track (abort always works)
        self._wait_for_end(active)

    @staticmethod
    def _refuse_repeat(active: ActiveTrial, abort: bool) -> None:
        """409 for an abort of a trial being aborted already, or a stop of one being stopped or aborted:
        the request changes nothing (so the audit log gets one entry per change, not one per request)."""
        if active.abort_requested:
            raise Conflict(f"trial {active.trial_id} is being aborted already (by an earlier request); "
                           "nothing more to do")
        if active.stop_requested and not abort:
            raise Conflict(f"trial {active.trial_id} is being stopped already (by an earlier request); "
                           "nothing more to do")

    def emergency_stop(self) -> dict:
        """Hold the robot at once and end the running trial as stopped (waits until its end is stored).

        On a real tank the service also sends "stop and hold" to the robot's address itself, so the
        robot holds whether or not a trial runs and however busy the worker is."""
        reason = "emergency stop: the robot holds still"
        sent = self._send_hold() if self.tank.kind == "real" else False
        active = self.tank.active
        if active is None or active.ended is not None:
            holder = None if self.tank.leases is None else self.tank.leases.holder_elsewhere(self.tank.name)
            if holder is not None:  # another service drives the tank: the stop goes there (and its answer)
                answer = self.tank.leases.send(self.tank.name, "estop", None, holder)
                return {**answer, "robot_hold_sent": bool(answer.get("robot_hold_sent")) or sent}
            return {"tank": self.tank.name, "trial_id": None, "robot_hold_sent": sent}
        active.command(EmergencyStop(reason))
        self._wait_for_end(active)
        return {"tank": self.tank.name, "trial_id": active.trial_id, "robot_hold_sent": True}

    def _driver_elsewhere(self, trial: Trial) -> str | None:
        """The other live service that drives the running ``trial``'s tank, else None."""
        if trial.status != TrialStatus.RUNNING or self.tank.leases is None:
            return None
        return self.tank.leases.holder_elsewhere(trial.tank)

    def _send_hold(self) -> bool:
        from controller.hardware.robot_udp import UdpRobotLink

        if not self.tank.setup.robot_udp:
            return False
        try:
            link = UdpRobotLink(self.tank.setup.robot_udp, self.tank.cfg)
        except (OSError, ValueError) as err:
            log.warning("emergency stop of tank %s: the robot's address did not resolve (%s)", self.tank.name, err)
            return False
        link.close()  # closing sends one "hold still" (target null, speed 0)
        return link.sent > 0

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

    def end_of(self, a: ActiveTrial, finish: Finish) -> tuple[str, str, dict | None, list[LogEvent]]:
        """(status, reason, summary, the track's events) of an ended worker, before anything is stored."""
        summary, status, reason = finish.summary, str(finish.reason), finish.detail
        if finish.reason == EndReason.FAILED and finish.error:  # it raised: detail is the error in one line
            line = finish.detail or " ".join((finish.error.strip().splitlines() or ["unknown error"])[-1].split())
            status, reason = TrialStatus.INTERRUPTED, f"the controller failed: {line}"
        elif finish.reason == EndReason.FAILED:  # it could not go on (a full data disk ...): detail says why
            status, reason = TrialStatus.INTERRUPTED, finish.detail or "the controller failed"
        elif self.tank.stopping and finish.reason in (EndReason.STOPPED, EndReason.ABORTED):
            status, reason = TrialStatus.INTERRUPTED, "interrupted: the service was shut down during the trial"
        events: list[LogEvent] = []
        if status == TrialStatus.INTERRUPTED and summary is None:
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

    def store_end(self, a: ActiveTrial, end: tuple[str, str, dict | None, list[LogEvent]]) -> None:
        """Store the trial's end with the events the database lacks; raises while the database refuses
        (the writer retries). An abort that arrived meanwhile makes it aborted."""
        status, reason, summary, events = end
        if a.abort_requested and status in (TrialStatus.COMPLETED, TrialStatus.STOPPED):
            status, reason = TrialStatus.ABORTED, "aborted by the experimenter"
        with Session(self.engine) as s:
            trial = s.get(Trial, a.trial_id)
            if trial.status == TrialStatus.RUNNING:  # (not if stored already by an earlier attempt)
                summary, events = with_real_end(status, summary, events)  # its real end, wherever written
                trial.status = status
                trial.ended_at = utcnow()
                trial.end_reason = fit_reason(reason or status)
                trial.summary = summary  # JSON-safe (the worker's Finish, or analyse_track)
                s.add(trial)
                store_real_end(s, trial.id, status, trial.end_reason, a.track_path)  # (before the merge: no twins)
                self._merge_events(s, trial.id, events)
                if status == TrialStatus.ABORTED:
                    realign_queued_modes(s, trial.experiment_id)  # an aborted trial does not count
            s.commit()
            s.refresh(trial)
            with self.tank.lock:
                if self.tank.active is a:
                    self.tank.active = None
                    if self.tank.leases is not None:  # the tank is free for any service again
                        self.tank.leases.release(self.tank.name)
            a.finished.set()
            self.tank.publish_trial(s, trial)
