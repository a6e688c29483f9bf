"""The control step (docs/method.md §2): one implementation for every world and pace.

One call of :meth:`TrialRun.step` is one control step (dt = 1 / control_rate_hz):

    observe the world -> advance the timeline (prompts, acknowledgements, emergence)
    -> behaviour (milling, or the mode's approach / lead) -> command the robot -> record -> advance

The world is simulated or real (controller.world.World); the pace is the caller's: unpaced in
``tankside simulate`` (:func:`run_unpaced`), real time or faster in the service (controller.pacing).

The timeline (controller/timeline.py, one method per stage): fish in the closed box, robot milling
(acclimatisation) -> the door opens (prompt ``door_opened``) -> milling until the fish has left the box
with its whole body (emergence; prompts to remove the lid and then the box fall due after 3 min each) ->
the trial clock starts and the mode's behaviour runs -> at the trial duration the robot stops and the
trial ends.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from controller import __version__
from controller.config import TanksideConfig, dump_config
from controller.experimenter import Experimenter, SimulatedExperimenter
from controller.geometry import Tank
from controller.modes import MODES, Mode
from controller.trial_log import PHASE_NAMES, STAGE_NAMES, EndReason, Event, Phase, Stage, StepRow
from controller.safety import SEEN, lost_tracking
from controller.statuses import TrialStatus
from controller.timeline import Timeline, TimelineParams
from controller.world import Observation, Pose, World

if TYPE_CHECKING:
    from controller.analysis.summary import TrialSummary

@dataclass(frozen=True)
class TrialPlan:
    """What a trial is: the mode (or None for fish without a robot), seed and the timeline's use."""

    mode: str | None
    seed: int
    use_start_box: bool = True


from controller.leaders import check_command as _check_command  # noqa: E402 - after Phase's import
from controller.leaders import make_observation as _make_observation  # noqa: E402

_LABEL_PHASES = {"milling": Phase.MILLING, "approach": Phase.APPROACH, "lead": Phase.LEAD,
                 "stopped": Phase.STOPPED}  # a leader's phase label as recorded (others: Phase.OTHER)


class TrialRun:
    """One trial, stepped by its caller. Thread use: step() from one thread; request_stop(),
    abort() and acknowledge() may come from another (they only set flags or queue acknowledgements)."""

    def __init__(
        self,
        cfg: TanksideConfig,
        *,
        plan: TrialPlan,
        world: World,
        track_path: str | Path | None,
        experimenter: Experimenter | None = None,
        behaviour_rng: np.random.Generator | None = None,
        extra_attrs: dict | None = None,
        in_memory: bool = False,
        leader=None,
        guard_paper_mode: bool = False,
    ) -> None:
        """``in_memory``: no track file; the rows stay in memory (controller.memory_track.MemoryTrack)
        and :meth:`finish` summarises them, with the same numbers as the file would give.
        ``leader``: a leader object (controller/leaders.py) to run instead of the one named by the plan's
        mode (the Gymnasium environment's); the plan's mode is then its name.
        ``guard_paper_mode``: run a paper mode through the plug-in path too (LeaderObservation, StepGuard,
        check_command; docs/leaders.md "Safety") instead of calling its behaviour directly; the same rows
        (tests/controller/test_leaders.py), slower (benchmarks/bench_trial.py's baseline)."""
        from controller.tracks import TrackWriter  # local: keeps import of the loop light

        self.cfg = cfg
        self.plan = plan
        self.world = world
        self.tank = Tank.from_config(cfg.tank)
        self.dt_s = cfg.dt_s
        self.experimenter = experimenter or SimulatedExperimenter(cfg.protocol.experimenter_reaction_s)
        self._tmpdir = None
        if in_memory:
            track_path = track_path or "<memory>"
        elif track_path is None:
            self._tmpdir = tempfile.TemporaryDirectory(prefix="tankside-")
            track_path = Path(self._tmpdir.name) / "trial.hdf5"
        self.track_path = Path(track_path)

        self.behaviour = None  # the protocol's milling (docs/method.md §2); for a paper mode also its leader
        self.leader = None  # controller.leaders: what drives the robot in the trial stage
        self.leader_spec = None
        self._direct = False  # a paper mode's behaviour called directly in the trial stage (_paper_step)
        if plan.mode is not None:
            from controller import leaders

            if not world.has_robot:
                raise ValueError(f"mode {plan.mode!r} needs a robot in the world")
            from controller.behaviour import Behaviour

            rng = behaviour_rng if behaviour_rng is not None else np.random.default_rng(plan.seed)
            if leader is not None:
                self.leader_spec = leaders.LeaderSpec(plan.mode, "in process", str(getattr(leader, "version", None)
                                                                                     or "unknown"), type(leader))
                self.behaviour = Behaviour(cfg, Mode.COMPETENT, np.random.default_rng(plan.seed), self.tank)
                self.leader = leader
                from controller.metrics import ScoreState

                self._scores = ScoreState(cfg.metrics, float(cfg.dt_s))
            elif plan.mode in MODES:
                self.behaviour = Behaviour(cfg, plan.mode, rng, self.tank)
                self.leader = leaders.PaperLeader(plan.mode, self.behaviour)
                self.leader_spec = leaders.LeaderSpec(plan.mode, "paper", __version__)
                self._direct = not guard_paper_mode
            else:
                try:
                    self.leader_spec = spec = leaders.find_leader(plan.mode)
                except leaders.LeaderError as err:
                    raise ValueError(str(err)) from None
                # milling only: the behaviour of the competent mode before the trial stage (its draws aside)
                self.behaviour = Behaviour(cfg, Mode.COMPETENT, np.random.default_rng(plan.seed), self.tank)
                self.leader = leaders.make_plugin(spec)
                from controller.metrics import ScoreState

                self._scores = ScoreState(cfg.metrics, float(cfg.dt_s))  # docs/method.md §3, for leaders without
            self._guard = leaders.StepGuard(leaders.STEP_BUDGET_S)
            self._leader_label = None
            self._leader_stopped: str | None = None  # why the leader was stopped (it is not called again)
            self._max_cap = leaders.max_speed_cap_cm_s(cfg)
            self._default_cap = leaders.default_speed_cap_cm_s(cfg)
            self._margin_cm = float(cfg.robot.target_margin_cm)
            self.leader.reset(int(plan.seed))

        fish_names = [f"fish_{i + 1}" for i in range(world.n_fish)]
        robot_name = "robot_1" if world.has_robot else None
        attrs = {
            "mode": plan.mode or "none",
            "seed": plan.seed,
            "software": f"tankside {__version__}",
            "configuration_toml": dump_config(cfg),
            "use_start_box": plan.use_start_box,
            **({"leader": self.leader_spec.name, "leader_version": self.leader_spec.version,
                "leader_source": self.leader_spec.source} if self.leader_spec is not None else {}),
            **(extra_attrs or {}),
        }
        if in_memory:
            from controller.memory_track import MemoryTrack as TrackWriter  # same interface, no file
        self.writer = TrackWriter(
            path=self.track_path,
            fish_names=fish_names,
            robot_name=robot_name,
            dt_s=self.dt_s,
            attrs=attrs,
            truth=world.provides_truth,
        )
        self.events: list[Event] = []
        self.step_index = 0
        self.status: str = TrialStatus.RUNNING  # then an EndReason (completed, stopped, aborted, failed)
        self.end_detail: str | None = None  # why it ended, in words
        self.done = False
        self._stop_reason: str | None = None
        self._abort_reason: str | None = None
        self._last_decision = None
        self._lost = SEEN  # controller/safety.py: hold the robot when tracking is lost too long
        self._hold_when_lost_s = cfg.robot.hold_when_lost_s
        self.emergency_hold = False  # set by emergency_stop(): the robot gets no target from then on
        self.video = None  # a controller.video.VideoRecorder: each step offers it the camera's frame

        reaction_s = self.experimenter.reaction_s if isinstance(self.experimenter, SimulatedExperimenter) else 0.0
        self.timeline = Timeline(TimelineParams.from_protocol(cfg.protocol, reaction_s), self.tank, world,
                                 self.experimenter, self._event, start_box=plan.use_start_box and plan.mode is not None)
        if self.timeline.stage == Stage.TRIAL and self.behaviour is not None:
            self._start_leader(0.0)

    @property
    def leader_checked(self) -> bool:
        """Whether the trial stage's commands pass the leader interface's checks (StepGuard, check_command):
        a plug-in's always, a paper mode's only with ``guard_paper_mode``."""
        return self.leader is not None and not self._direct

    def timeline_params(self) -> TimelineParams:
        """This trial's timeline parameters as one typed record (the experimenter's reaction: 0 without a
        simulated experimenter)."""
        return self.timeline.params

    @property
    def stage(self) -> Stage:
        return self.timeline.stage

    @property
    def pending_prompts(self) -> list[str]:
        """The prompts the experimenter has not acknowledged yet, oldest first."""
        return self.timeline.pending_prompts

    def next_prompt(self) -> tuple[str, float] | None:
        """The next timed prompt (controller/timeline.py) as (kind, due_at_s in track time), or None."""
        return self.timeline.next_prompt()

    # -- requests from outside (any thread) ----------------------------------------------------------
    def request_stop(self, reason: str = "stopped by the experimenter") -> None:
        """End the trial early at the next step; the data are kept and analysed."""
        self._stop_reason = reason

    def abort(self, reason: str = "aborted by the experimenter") -> None:
        """End the trial at the next step; the track is kept but the trial does not count."""
        self._abort_reason = reason

    def emergency_stop(self, reason: str = "emergency stop") -> None:
        """Hold the robot from the next command on (no target, speed 0) and end the trial as stopped.
        The world's ``hold_now`` (a real tank's link) is asked by the caller, at once, from its thread."""
        self.emergency_hold = True
        self._stop_reason = reason

    def acknowledge(self, kind: str) -> None:
        ack = getattr(self.experimenter, "acknowledge", None)
        if ack is None:
            raise ValueError("this trial's experimenter is simulated; it acknowledges by itself")
        ack(kind)

    # -- the step --------------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    @property
    def trial_time_s(self) -> float | None:
        start = self.timeline.trial_start_t
        return None if start is None else self.t_s - start

    def _event(self, t_s: float, type_: str, text: str, *, prompt_kind: str | None = None,
               stage: Stage | None = None, end_reason: EndReason | None = None) -> None:
        ev = Event(t_s, type_, text, prompt_kind=prompt_kind,
                   stage=None if stage is None else STAGE_NAMES[stage],
                   end_reason=None if end_reason is None else EndReason(end_reason).value)
        self.events.append(ev)
        self.writer.add_event(ev)

    def _end(self, t: float, status: EndReason, reason: str) -> None:
        self.status = status
        self.end_detail = reason
        self.timeline.stage = Stage.ENDED
        self._event(t, "stage", f"ended ({status}): {reason}", stage=Stage.ENDED, end_reason=status)

    def step(self) -> StepRow:
        """One control step. Returns the record of what was seen and done."""
        if self.done:
            raise RuntimeError("the trial has ended")
        t = self.step_index * self.dt_s  # self.t_s
        world = self.world
        obs = world.observe()
        if self.video is not None:  # never waits: a frame the encoder cannot take is dropped and counted
            self.video.offer(world.last_frame, t)
        if self._abort_reason is not None:
            self._end(t, EndReason.ABORTED, self._abort_reason)
        elif self._stop_reason is not None:
            self._end(t, EndReason.STOPPED, self._stop_reason)
        elif self.writer.failure is not None:  # the disk refused the track longer than the writer holds it
            self._end(t, EndReason.FAILED, self.writer.failure)
        else:
            now = self.timeline.advance(obs, t)
            if now.trial_started:
                self._start_leader(t)
            elif now.stop is not None:
                self._stop_reason = now.stop  # ends the trial at the next step
            elif now.completed is not None:
                self._end(t, EndReason.COMPLETED, now.completed)

        stage = self.stage
        behaviour = self.behaviour
        fish0 = obs.fish[0] if obs.fish else None
        if behaviour is None:
            phase, target, cap = Phase.STOPPED, None, 0.0
            carefulness = avoidance = follow = math.nan
        else:
            if stage == Stage.TRIAL:
                phase, target, cap, carefulness, avoidance, follow = self._lead_step(obs, fish0, t)
            else:
                d = behaviour.stop(t) if stage == Stage.ENDED else behaviour.mill(obs.robot, t)
                if stage == Stage.ENDED and self._leader_label is not None and self.leader_spec.factory is not None:
                    d.events = [Event(t, "phase", f"{self._leader_label} -> stopped: trial ended")]
                    self._leader_label = PHASE_NAMES[Phase.STOPPED]
                for ev in d.events:
                    self.events.append(ev)
                    self.writer.add_event(ev)
                phase, target, cap = d.phase, d.target_cm, d.speed_cap_cm_s
                carefulness, avoidance, follow = d.carefulness, d.avoidance_score, d.follow_score
                if self.leader_spec.factory is not None and stage == Stage.ENDED:
                    sc = self._scores
                    carefulness, avoidance, follow = math.nan, sc.avoidance, sc.follow
            if world.has_robot:
                target, cap = self._safe_command(obs, stage, t, target, cap)
                world.command(target, cap)

        start = self.timeline.trial_start_t
        rec = StepRow(self.step_index, t, stage, phase, obs.fish, obs.robot, target, carefulness, avoidance,
                      follow, obs.quality, obs.truth_fish, obs.truth_robot, None if start is None else t - start)
        self.writer.append(rec)
        if (news := self.writer.take_news()) is not None:  # the data disk filled up or took the track again
            self._event(t, "disk", news)
        self.step_index += 1
        if stage == Stage.ENDED:
            self.done = True
        else:
            world.advance()
        return rec

    def _start_leader(self, t: float) -> None:
        """The trial clock starts: the paper's behaviour to its approach; a plug-in's scores to their start."""
        if self.leader_spec.factory is None:
            self.behaviour.start_trial(t)
        else:
            self._scores.reset()

    def _lead_step(self, obs: Observation, fish0: Pose | None, t: float):
        """One trial step of the leader (controller/leaders.py): its observation, its step under the guard
        (an exception or a step over the budget stops the trial: the robot holds, the reason is an event),
        its command checked against the tank and the speed caps. Returns phase, target, cap, carefulness,
        avoidance and follow score."""
        if self._direct:
            return self._paper_step(fish0, obs.robot, t)
        plugin = self.leader_spec.factory is not None
        lobs = _make_observation(t, self.dt_s, "trial", fish0, obs.robot, t - self.timeline.trial_start_t,
                                self.tank.half_width_cm, self.tank.half_height_cm)
        if plugin:  # the scores of docs/method.md §3, kept by the loop for a leader that does not
            sc = self._scores
            if lobs.fish_xy_cm is None or lobs.robot_xy_cm is None:
                sc.mark_lost()
            else:
                sc.update(*lobs.fish_xy_cm, *lobs.robot_xy_cm)
        if self._leader_stopped is not None:  # stopped in an earlier step: hold until the trial ends
            return self._held_phase(), None, 0.0, math.nan, *self._scores_now()
        cmd, problem = self._guard.call(self.leader.step, lobs)
        if problem is None:
            for ev in getattr(cmd, "events", ()) or ():
                self.events.append(ev)
                self.writer.add_event(ev)
            target, cap, problem = _check_command(cmd, self.tank.half_width_cm, self.tank.half_height_cm,
                                                 self._margin_cm, self._default_cap, self._max_cap)
        if problem is not None:
            reason = f"leader {self.leader_spec.name!r} stopped: {problem}"
            self._leader_stopped = reason
            self._event(t, "leader", reason)
            self._event(t, "safety", "the robot holds still")
            if self._stop_reason is None:
                self._stop_reason = reason
            return self._held_phase(), None, 0.0, math.nan, *self._scores_now()
        label = str(cmd.phase)
        if plugin:
            if label != self._leader_label:
                self._event(t, "phase", f"{self._leader_label or 'milling'} -> {label}: leader {self.leader_spec.name}")
                self._leader_label = label
            phase = _LABEL_PHASES.get(label, Phase.OTHER)
            av = self._scores.avoidance if cmd.avoidance_score is None else float(cmd.avoidance_score)
            fo = self._scores.follow if cmd.follow_score is None else float(cmd.follow_score)
            ca = math.nan if cmd.carefulness is None else float(cmd.carefulness)
            return phase, target, cap, ca, av, fo
        return _LABEL_PHASES[label], target, cap, cmd.carefulness, cmd.avoidance_score, cmd.follow_score

    def _paper_step(self, fish: Pose | None, robot: Pose | None, t: float):
        """One trial step of a paper mode (docs/method.md §3-§6): its behaviour called directly, without
        the leader interface's LeaderObservation, Command, StepGuard and check_command. The software's own
        behaviour keeps the same bounds by construction (targets clamped ``robot.target_margin_cm`` inside
        the walls, speed caps at most the approach cap at carefulness 0); ``guard_paper_mode`` runs the
        checked path, with the same rows. Unseen (NaN) poses are None, as in make_observation."""
        if fish is not None and not (fish.x_cm == fish.x_cm and fish.y_cm == fish.y_cm):
            fish = None
        if robot is not None and not (robot.x_cm == robot.x_cm and robot.y_cm == robot.y_cm):
            robot = None
        d = self.behaviour.step(fish, robot, t)
        if d.events:
            for ev in d.events:
                self.events.append(ev)
                self.writer.add_event(ev)
        return d.phase, d.target_cm, d.speed_cap_cm_s, d.carefulness, d.avoidance_score, d.follow_score

    def _held_phase(self) -> Phase:
        return self.behaviour.phase if self.leader_spec.factory is None else Phase.STOPPED

    def _scores_now(self) -> tuple[float, float]:
        sc = self._scores if self.leader_spec.factory is not None else self.behaviour.scores
        return sc.avoidance, sc.follow

    def _safe_command(self, obs: Observation, stage: Stage, t: float, target, cap):
        """The behaviour's command, or "hold still" after an emergency stop or while tracking has been
        lost for ``robot.hold_when_lost_s`` (controller/safety.py; an event when holding starts and ends)."""
        if self.emergency_hold:
            return None, 0.0
        seen = obs.robot is not None and (stage != Stage.TRIAL or bool(obs.fish) and obs.fish[0] is not None)
        prev = self._lost
        if seen and prev is SEEN:  # most steps: seen, and seen before (lost_tracking's answer, no event)
            return target, cap
        self._lost = now = lost_tracking(prev, seen, t, self._hold_when_lost_s)
        if now.holding and not prev.holding:
            what = "the replica" if obs.robot is None else "the fish"
            self._event(t, "safety", f"tracking of {what} lost for {t - now.since_s:.1f} s: the robot holds still")
        elif prev.holding and not now.holding:
            self._event(t, "safety", f"tracking is back after {t - prev.since_s:.1f} s: the robot moves again")
        if now.holding:
            return None, 0.0
        return target, cap

    # -- the end ---------------------------------------------------------------------------------------
    def finish(self) -> TrialSummary | None:
        """Close the track file and return the per-trial summary (docs/method.md §8); None for an aborted trial.

        The summary is computed from the written file by the same code as ``tankside analyze``, so
        both always give the same numbers.
        """
        from controller.analysis.summary import summarise
        from controller.tracks import read_track

        self.writer.close()
        if self.video is not None:
            self.video.close()
        self.world.close()
        if self.status == EndReason.ABORTED:
            return None
        in_memory = self.writer.memory_track()  # kept in memory: the Track the file would have given
        if in_memory is not None:
            return summarise(in_memory, self.cfg)
        if self.writer.disk_problem is not None:  # the disk refused the end: the file's rows and those in memory
            if self.status != EndReason.FAILED:
                self.status, self.end_detail = EndReason.FAILED, self.writer.failure
                self._event(self.t_s, "disk", self.writer.failure)
            track = self.writer.unwritten_track
            return None if track is None else summarise(track, self.cfg)
        summary = summarise(read_track(self.track_path), self.cfg)
        write_summary(self.track_path, summary)
        return summary

    def cleanup(self) -> None:
        if self._tmpdir is not None:
            self._tmpdir.cleanup()


def write_summary(path: Path, summary: TrialSummary) -> None:
    """Store the summary with the track (attribute ``/tankside.summary``, JSON)."""
    import json

    import h5py

    with h5py.File(path, "a") as f:
        f.require_group("tankside").attrs["summary"] = json.dumps(summary)


def run_unpaced(run: TrialRun) -> TrialSummary | None:
    """Step the trial as fast as the machine allows and return its summary."""
    step = run.step
    while not run.done:
        step()
    return run.finish()


def simulated_trial(
    cfg: TanksideConfig,
    mode: str | None,
    seed: int,
    track_path: str | Path | None,
    *,
    n_fish: int = 1,
    robot: bool = True,
    camera: bool = False,
    resolution: int = 1024,
    experimenter: Experimenter | None = None,
    in_memory: bool = False,
    guard_paper_mode: bool = False,
) -> TrialRun:
    """A trial in the simulated tank. ``mode=None`` with ``robot=False``: fish only, no start box.
    ``in_memory``: no track file, the summary from memory; ``guard_paper_mode``: see TrialRun."""
    from controller.sim.world import SimulatedWorld

    seeds = np.random.SeedSequence(seed).spawn(3)
    use_box = robot and mode is not None
    world: World = SimulatedWorld(
        cfg, np.random.default_rng(seeds[0]), n_fish=n_fish, with_robot=robot, fish_in_box=use_box
    )
    extra = {"world": "simulated", "camera": bool(camera)}
    if camera:
        from controller.tracking.world import TrackedWorld

        world = TrackedWorld(world, cfg, resolution=resolution, seed=int(seeds[2].generate_state(1)[0]))
        extra["camera_resolution_px"] = resolution
    return TrialRun(
        cfg,
        plan=TrialPlan(mode=mode if robot else None, seed=seed, use_start_box=use_box),
        world=world,
        track_path=track_path,
        experimenter=experimenter,
        behaviour_rng=np.random.default_rng(seeds[1]),
        extra_attrs=extra,
        in_memory=in_memory,
        guard_paper_mode=guard_paper_mode,
    )
