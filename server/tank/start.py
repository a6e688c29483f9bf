"""Starting a trial on a tank (a collaborator of TankService, server/tank/service.py): check that the tank and the trial
can, claim the trial in the database by one conditional UPDATE, build its TrialJob and start its worker
process; a worker that does not start puts the trial back in the queue.
"""

from __future__ import annotations

import threading
from pathlib import Path

from sqlalchemy import update
from sqlmodel import Session, select

from controller.config import TanksideConfig
from controller.statuses import TrialStatus
from server.tank.active_trial import ActiveTrial
from server.errors import Conflict, NotFound
from server.experiment_results import with_trial_values
from server.models import Experiment, Fish, Trial, utcnow
from server.settings import TRACKS_DIR_NAME
from server.tank.setup import setup_sim_camera, video_settings_of
from server.tank.trial_process import TrialNotBuilt, TrialProcess
from server.tank.worker import RealTank, TrialJob


def trial_config(base: TanksideConfig, exp: Experiment) -> TanksideConfig:
    """The controller configuration of one trial: the service's, with the experiment's duration."""
    return base.with_trial_duration(exp.trial_duration_s)


def check_video_space(data_dir: Path, cfg: TanksideConfig, simulated: bool) -> None:
    """409 with the figures when the data disk cannot hold the trial's expected video (the longest the
    timeline can take: acclimatisation, the longest emergence and the trial; docs/video.md, "Disk")."""
    import shutil

    from controller.video.settings import expected_video_bytes

    p = cfg.protocol
    duration_s = p.acclimatisation_s + p.max_emergence_s + p.trial_duration_s
    side = cfg.camera.resolution_px if simulated else 2040
    need = expected_video_bytes(duration_s, side, side)
    Path(data_dir).mkdir(parents=True, exist_ok=True)
    free = shutil.disk_usage(data_dir).free
    if free < need:
        raise Conflict(f"the data disk cannot hold this trial's video: {need / 1e6:.0f} MB expected for "
                       f"{duration_s:.0f} s at {side} x {side} px, {free / 1e6:.0f} MB free; free some space, "
                       "or turn the tank's record_video off")


class TrialStarter:
    """A tank's start of a trial: a collaborator of its TankService (``tank``: the running trial, the
    set-up and configuration, the lock, the reader thread), with the database and the settings it uses."""

    def __init__(self, tank, engine, settings, hub) -> None:
        self.tank = tank
        self.engine = engine
        self.settings = settings
        self.hub = hub
        self.data_dir = Path(settings.data_dir)

    def start(self, trial_id: int) -> None:
        with self.tank.lock:
            if self.tank.stopping:
                raise Conflict("the service is shutting down")
            if self.tank.active is not None and self.tank.active.end_pending:
                raise Conflict(
                    f"trial {self.tank.active.trial_id} has ended on tank {self.tank.name}, but its end is not stored yet "
                    f"({self.tank.active.store_refused or 'the database has not answered'}); it is stored as soon as "
                    "the database answers, then the tank takes the next trial")
            if self.tank.active is not None:
                raise Conflict(
                    f"trial {self.tank.active.trial_id} is running on tank {self.tank.name}; stop or abort it before "
                    "starting another there (or start this one on another tank)"
                )
            with Session(self.engine) as s:
                trial = s.get(Trial, trial_id)
                if trial is None:
                    raise NotFound(f"trial {trial_id} not found")
                if trial.status != TrialStatus.QUEUED:
                    raise Conflict(f"trial {trial_id} is {trial.status}; only a queued trial can be started")
                other = s.exec(select(Trial).where(Trial.status == TrialStatus.RUNNING, Trial.tank == self.tank.name)).first()
                if other is not None:
                    holder = None if self.tank.leases is None else self.tank.leases.holder_elsewhere(self.tank.name)
                    where = "" if holder is None else f", driven by the service {holder}"
                    raise Conflict(f"trial {other.id} is running on tank {self.tank.name}{where}; stop or abort it "
                                   "before starting another there")
                exp = s.get(Experiment, trial.experiment_id)
                fish = s.get(Fish, trial.fish_id)
                cfg = with_trial_values(trial_config(self.tank.cfg, exp), trial)  # a pre-trial's reference, if any
                video = video_settings_of(self.tank.setup)
                if video is not None:
                    check_video_space(self.data_dir, cfg, self.tank.setup.sim_camera)
                rel = f"{TRACKS_DIR_NAME}/trial-{trial.id:05d}-{trial.mode}.hdf5"
                leases = self.tank.leases
                if leases is not None:  # 409 naming the service that drives the tank now
                    leases.acquire(self.tank.name)
                try:
                    self._claim(s, trial, rel, self.tank.name)
                except BaseException:
                    if leases is not None:
                        leases.release(self.tank.name)
                    raise
                path = self.data_dir / rel
                path.parent.mkdir(parents=True, exist_ok=True)
                if path.exists():  # left by a start that failed before it was stored
                    path.unlink()
                active = ActiveTrial(trial_id=trial.id, mode=trial.mode, track_path=path, cfg=cfg)
                job = TrialJob(
                    trial_id=trial.id, cfg=cfg, mode=trial.mode, seed=trial.seed, track_path=str(path),
                    manual=self.tank.manual, speed=self.tank.speed, min_publish_s=self.tank.min_publish_s,
                    attrs={"trial_id": trial.id, "experiment": exp.name, "fish_tag": fish.tag,
                           "tank": self.tank.kind, "tank_name": self.tank.name},
                    real=self._real_tank(), sim_camera=setup_sim_camera(self.tank.setup),
                    camera_fps=self.settings.camera_fps, video=video,
                )
                try:
                    active.process = TrialProcess.start(job)
                except BaseException as err:  # a camera that does not open ...: 409, the trial stays queued
                    self._unclaim(s, trial.id)
                    if leases is not None:
                        leases.release(self.tank.name)
                    if isinstance(err, TrialNotBuilt):
                        raise Conflict(str(err)) from None
                    raise
                self.tank.active = active
                self.tank.health = self.tank.camera = None  # the new trial's come with its first messages
                self.tank.last_trial_id = trial.id
                self.tank.last_steps = active.step_durations_s
                self.tank.last_late = active.step_late_s
                self.tank.to_loop(self.hub.reset_trace)
                threading.Thread(target=self.tank.read_worker, args=(active,), daemon=True,
                                 name=f"tankside-reader-{trial.id}").start()
                self.tank.publish_trial(s, trial)

    @staticmethod
    def _claim(s: Session, trial: Trial, rel: str, tank: str) -> None:
        """Store the trial as running before its worker starts, by one conditional UPDATE (queued ->
        running): of two requests, or two services on one database, starting it at the same moment
        exactly one changes the row; the other gets 409 and starts nothing."""
        claimed = s.execute(update(Trial).where(Trial.id == trial.id, Trial.status == TrialStatus.QUEUED)
                            .values(status=TrialStatus.RUNNING, started_at=utcnow(), track_file=rel, tank=tank)).rowcount
        if claimed != 1:
            s.rollback()
            raise Conflict(f"trial {trial.id} is running already: another request or service started it")
        s.commit()  # uq_trial_one_running: IntegrityError (409) if another trial runs on the tank meanwhile
        s.refresh(trial)

    @staticmethod
    def _unclaim(s: Session, trial_id: int) -> None:
        """The worker did not start: the trial goes back to the queue."""
        s.rollback()
        s.execute(update(Trial).where(Trial.id == trial_id, Trial.status == TrialStatus.RUNNING)
                  .values(status=TrialStatus.QUEUED, started_at=None, track_file=None))
        s.commit()

    def _real_tank(self) -> RealTank | None:
        """The real tank's set-up for the worker, None on a simulated tank."""
        st = self.tank.setup
        if st.kind != "real":
            return None
        return RealTank(camera=st.camera, tank_corners=st.corners, robot_udp=st.robot_udp,
                        background=None if st.background is None else str(Path(st.background).resolve()))
