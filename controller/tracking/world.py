"""A simulated world seen through the camera: the behaviour gets tracked poses, not the truth.

Each :meth:`TrackedWorld.observe` renders the inner world's true state with the simulated top camera
(controller.sim.camera), tracks the frame (controller.tracking.tracker) and returns the tracked poses
(None where a target is lost) with the inner world's truth alongside and the tracking quality. Commands,
the box and the clock are passed through to the inner world.

Set-up, as at the tank: the calibration takes the tank corners as the renderer draws them (an operator
clicks them once); the background is the median of frames of the empty tank (taken before the animals go
in); in the first frame each target is labelled at its true position (as an operator marks the fish and
the replica once), and from then on the tracker is on its own. The robot's prior is dead-reckoned from
the commands: the docs/method.md §7 drive model (controller.robot.simulated) run on the commands from the last pose at
which the robot was tracked on its own, as a real robot's odometry would report it. In an overlap with a
fish the robot is placed there, and the fish by its free end.

:meth:`accuracy` sums up the tracked poses against the truth.
"""

from __future__ import annotations

import math

import numpy as np

from controller.config import TanksideConfig
from controller.health import TrackingState
from controller.sim.camera import CameraRenderer, entities_from_observation
from controller.tracking.background import BackgroundModel
from controller.tracking.calibration import Calibration
from controller.tracking.sources import next_buffer
from controller.tracking.tracker import TrackResult, Tracker
from controller.world import Observation, Pose


class AccuracyReport:
    """Tracking errors against the truth, accumulated frame by frame (positions cm, headings rad)."""

    def __init__(self, n_fish: int, has_robot: bool, identity_margin_cm: float, identity_min_frames: int = 1) -> None:
        self.n = n_fish + (1 if has_robot else 0)
        self.margin = identity_margin_cm
        self.min_frames = max(1, int(identity_min_frames))
        self.frames_swapped = 0
        self.pos_err: list[float] = []
        self.head_err: list[float] = []
        self.frames = 0
        self.frames_lost = 0
        self.frames_predicted = 0
        self.identity_switches = 0
        self._swapped = [0] * self.n  # consecutive frames on another entity's truth

    def add(self, tracked: list[Pose | None], truth: list[Pose | None], quality: list[float]) -> None:
        self.frames += 1
        if any(p is None for p, t in zip(tracked, truth) if t is not None):
            self.frames_lost += 1
        if any(0.0 < q < 0.5 for q in quality):
            self.frames_predicted += 1
        for i, (p, t) in enumerate(zip(tracked, truth)):
            if p is None or t is None:
                continue
            e = math.hypot(p.x_cm - t.x_cm, p.y_cm - t.y_cm)
            self.pos_err.append(e)
            self.head_err.append(abs((p.heading_rad - t.heading_rad + math.pi) % (2 * math.pi) - math.pi))
            # an identity switch: this track is nearer (by a margin) to another entity's truth than its own,
            # for at least min_frames frames in a row (single frames of a bad split count as frames_swapped)
            other = min(
                (math.hypot(p.x_cm - o.x_cm, p.y_cm - o.y_cm) for k, o in enumerate(truth) if k != i and o is not None),
                default=math.inf,
            )
            if other + self.margin < e:
                self._swapped[i] += 1
                self.frames_swapped += 1
                if self._swapped[i] == self.min_frames:  # long enough to be a switch, not a bad split
                    self.identity_switches += 1
            else:
                self._swapped[i] = 0

    def summary(self) -> dict:
        pe = np.asarray(self.pos_err)
        he = np.degrees(np.asarray(self.head_err))
        return {
            "position_error_median_cm": float(np.median(pe)) if pe.size else None,
            "position_error_p99_cm": float(np.percentile(pe, 99)) if pe.size else None,
            "heading_error_median_deg": float(np.median(he)) if he.size else None,
            "identity_switches": int(self.identity_switches),
            "frames_lost": int(self.frames_lost),
            "frames": int(self.frames),
            "frames_predicted": int(self.frames_predicted),
            "frames_swapped": int(self.frames_swapped),
        }


class TrackedWorld:
    """controller.world.World over a SimulatedWorld, observed through the rendered camera and the tracker."""

    provides_truth = True  # the inner world's truth travels beside the tracked poses
    has_camera = True

    def __init__(self, inner, cfg: TanksideConfig, resolution: int = 1024, seed: int = 0) -> None:
        self.inner = inner
        self.cfg = cfg
        self.dt_s = inner.dt_s
        self.n_fish = inner.n_fish
        self.has_robot = inner.has_robot
        self.renderer = CameraRenderer(cfg.camera, cfg.tank, resolution_px=resolution, seed=seed)
        self.calibration = Calibration(self.renderer.tank_corners_px(), cfg.tank.width_cm, cfg.tank.height_cm)
        tc = cfg.tracking
        _, box = entities_from_observation(inner.observe(), inner, cfg.robot.body_length_cm)
        empty = [self.renderer.render([], box) for _ in range(min(tc.background_samples, cfg.camera.noise_bank_size * 2))]
        self.background = BackgroundModel.from_frames(empty, rate=tc.background_rate, stripes=tc.background_stripes)
        self.tracker = Tracker(
            tc,
            self.calibration,
            self.background,
            fish_lengths_cm=list(inner.fish_body_lengths_cm),
            robot_length_cm=cfg.robot.body_length_cm if inner.has_robot else None,
            dt_s=self.dt_s,
        )
        self.report = AccuracyReport(self.n_fish, self.has_robot, tc.identity_margin_cm, tc.identity_min_frames)
        self._first = True
        self._model = None  # the robot's motion model, started at its first tracked pose
        self.tracker._trust_prior = True
        self._target: tuple[float, float] | None = None
        self._cap = 0.0
        self.last_frame: np.ndarray | None = None
        self.last_result: TrackResult | None = None
        self.frame_buffers = None  # the video recorder: the camera renders into the slot it hands out

    # -- World ------------------------------------------------------------------------------------
    def observe(self) -> Observation:
        truth = self.inner.observe()
        ents, box = entities_from_observation(truth, self.inner, self.cfg.robot.body_length_cm)
        buf = next_buffer(self.frame_buffers)
        frame = self.renderer.render(ents, box, out=buf)
        labels = None
        if self._first:
            labels = [(p.x_cm, p.y_cm) for p in truth.truth_fish]
            if truth.truth_robot is not None:
                labels.append((truth.truth_robot.x_cm, truth.truth_robot.y_cm))
            self._first = False
        res = self.tracker.update(frame, truth.t_s, robot_prior_cm=self._robot_prior(), labels_cm=labels)
        self.last_frame, self.last_result = frame, res
        self._sync_model(res)
        tracked = list(res.fish) + ([res.robot] if self.has_robot else [])
        true = list(truth.truth_fish) + ([truth.truth_robot] if self.has_robot else [])
        quality = list(res.fish_quality) + ([res.robot_quality] if self.has_robot else [])
        self.report.add(tracked, true, quality)
        return Observation(
            truth.t_s,
            list(res.fish),
            res.robot,
            quality=res.quality,
            truth_fish=truth.truth_fish,
            truth_robot=truth.truth_robot,
            fish_quality=list(res.fish_quality),
        )

    def _robot_prior(self) -> tuple[float, float] | None:
        """The robot's expected position: its motion model (the docs/method.md §7 differential drive of
        controller.robot.simulated, the controller's knowledge of its own robot) run on the commands
        from the last well-tracked pose, as odometry would report it on a real robot."""
        if self._model is None or not self.tracker.targets[-1].active:
            return None
        return (self._model.x_cm, self._model.y_cm)

    def command(self, target_cm, speed_cap_cm_s: float) -> None:
        self._target = target_cm
        self._cap = speed_cap_cm_s
        if self._model is not None:
            self._model.send(target_cm, speed_cap_cm_s)
        self.inner.command(target_cm, speed_cap_cm_s)

    def advance(self) -> None:
        if self._model is not None:
            self._model.step()
        self.inner.advance()

    def _sync_model(self, res: TrackResult) -> None:
        """Put the motion model back onto the tracked pose whenever the robot was measured on its own."""
        if not self.has_robot:
            return
        r = res.robot
        if r is None or res.robot_quality < 1.0:
            return
        if self._model is None:
            from controller.geometry import Tank
            from controller.robot.simulated import SimulatedRobot

            self._model = SimulatedRobot(self.cfg, Tank.from_config(self.cfg.tank), r.x_cm, r.y_cm, r.heading_rad)
            if self._target is not None:
                self._model.send(self._target, self._cap)
        else:
            self._model.x_cm, self._model.y_cm, self._model.heading_rad = r.x_cm, r.y_cm, r.heading_rad

    def set_door_open(self, is_open: bool) -> None:
        self.inner.set_door_open(is_open)

    def remove_lid(self) -> None:
        self.inner.remove_lid()

    def remove_box(self) -> None:
        self.inner.remove_box()

    def close(self) -> None:
        self.inner.close()

    # -- passthrough of what the renderer and the loop read -----------------------------------------
    def __getattr__(self, name: str):
        # box_present, lid_present, door_open, fish_body_lengths_cm, t_s, ... of the inner world
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def link_state(self) -> None:
        return None  # a simulated robot: no link

    def latency(self) -> None:
        return None

    def tracking_state(self) -> TrackingState:
        """The tracking's counters for the live page (as RealTankWorld.tracking_state): frames, frames
        lost, frames predicted, identity confidence (the lowest per-fish quality of the last frame)."""
        rep, res = self.report, self.last_result
        fq = list(res.fish_quality) if res is not None else []
        return TrackingState(frames=rep.frames, frames_lost=rep.frames_lost, predicted=rep.frames_predicted,
                             identity_confidence=round(min(fq), 3) if fq else None,
                             quality=None if res is None else round(float(res.quality), 3), lost_now=False)

    def accuracy(self) -> dict:
        return self.report.summary()
