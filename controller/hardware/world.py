"""The real tank behind controller.world.World: a camera, the calibration, the tracker and the robot link.

One :meth:`RealTankWorld.observe` per control step reads the next camera frame (waiting at most
``frame_timeout_s``), tracks it (controller.tracking.tracker) and returns the tracked poses. There is no
truth on a real tank (``truth_fish`` / ``truth_robot`` are None). A step without a frame (the camera timed
out, failed, ended or is being reopened, or sent a frame of the wrong size) is *lost*: every pose None and quality 0, so the
behaviour holds the robot still, and this world also refuses to send a target in such a step
(defence in depth). Lost frames are counted (:meth:`stats`) and announced as events when the camera state
changes.

:meth:`command` sends the target over the link (controller.robot.link.RobotLink, e.g. the UDP link of
controller.hardware.robot_udp) together with the replica's tracked pose when the link takes it.
:meth:`advance` only counts the step: time passes in the real world, and the next ``observe`` waits for
the next frame. The door, the lid and the box are the experimenter's hands: the timeline prompts them and
``set_door_open`` / ``remove_lid`` / ``remove_box`` only note that they were done.

An outside tracker instead of the camera: a source with ``gives_poses`` (controller.hardware.biotracker:
BioTracker's pose stream) yields poses, not images; the world then has no background and no tracker of
its own (``tracker`` is None) and turns each PoseFrame into the Observation as it comes (a replica the
tracker does not report is taken from the robot's fresh odometry).

End-to-end latency: from the frame's capture (``Frame.captured_s``, else when the frame reached
``observe``) to the moment the step's command datagram was handed to the link; the last
``latency_window`` values are kept, :meth:`latency` gives their median and 99th percentile in s.

The replica's prior for the tracker (which blob is the robot): the robot's own odometry when it reports
one that is fresh, otherwise the last tracked position moved towards the commanded target at the speed cap
(blended with the constant-velocity prediction), as in controller.tracking.world.TrackedWorld.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

from controller.config import TanksideConfig
from controller.hardware.settings import DEFAULT, HardwareSettings
from controller.health import Latency, LinkState, TrackingState
from controller.trial_log import Event
from controller.tracking.background import BackgroundModel, median_background
from controller.tracking.calibration import Calibration
from controller.tracking.sources import to_grey
from controller.tracking.tracker import FrameError, Tracker
from controller.world import Observation


class HardwareError(ValueError):
    """A real-tank set-up that cannot start (camera, corners, background, robot address); one line."""


def load_background(path: str | Path) -> np.ndarray:
    """An image of the empty tank (any format OpenCV reads) as a grey uint8 array."""
    p = Path(path)
    if not p.is_file():
        raise HardwareError(f"background image not found: {p}")
    img = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise HardwareError(f"cannot read the background image {p} (not an image OpenCV reads)")
    if img.dtype != np.uint8:
        img = cv2.convertScaleAbs(img, alpha=255.0 / max(1.0, float(img.max())))
    return np.ascontiguousarray(to_grey(img))


def sample_background(source, n: int, interval_s: float, timeout_s: float) -> np.ndarray:
    """The median of ``n`` frames of ``source``: spread over the whole file for a video (``sample``), else
    frames at least ``interval_s`` apart as they come (a live camera: the animals should be moving)."""
    sample = getattr(source, "sample", None)
    frames: list[np.ndarray] = []
    if callable(sample):
        frames = sample(n)
    else:
        last_t = -math.inf
        while len(frames) < n:
            f = source.read(timeout_s)
            if f is None:
                raise HardwareError(f"the camera gave {len(frames)} of {n} background frames, then: {source.status}")
            if f.t_s - last_t >= interval_s:
                frames.append(f.image)
                last_t = f.t_s
    if not frames:
        raise HardwareError("no frame could be read from the camera for the background")
    try:
        return median_background(frames)
    except ValueError as err:
        raise HardwareError(f"background frames: {err}") from None


class RealTankWorld:
    """controller.world.World of a real tank (or of the robot emulator); see the module docstring.

    ``on_event(Event)`` (optional) receives the world's events (camera lost / back, tracking losses);
    the trial built by :func:`controller.hardware.trial.real_trial` records them with its own.
    """

    provides_truth = False  # a real tank knows only what the camera sees: no /tankside/truth in its tracks
    latency_window = 1500  # latencies kept for the median and p99 (a minute at 25 Hz)

    def __init__(
        self,
        cfg: TanksideConfig,
        source,
        calibration: Calibration,
        link=None,
        *,
        n_fish: int = 1,
        background: np.ndarray | None = None,
        fish_lengths_cm: list[float] | None = None,
        labels_cm: list[tuple[float, float] | None] | None = None,
        settings: HardwareSettings = DEFAULT,
        on_event: Callable[[Event], None] | None = None,
    ) -> None:
        if n_fish < 1:
            raise HardwareError(f"a real tank needs at least one fish to track, got {n_fish}")
        self.cfg = cfg
        self.dt_s = cfg.dt_s
        self.n_fish = int(n_fish)
        self.link = link
        self.has_robot = link is not None
        self.source = source
        self.calibration = calibration
        self.settings = settings
        self.on_event = on_event
        self._timeout = settings.frame_timeout_s
        self._odo_age = settings.odometry_max_age_s
        tc = cfg.tracking
        self.latency_s: float | None = None
        self._latencies: collections.deque = collections.deque(maxlen=self.latency_window)
        self._captured_s: float | None = None
        self.step_index = 0
        self.frames = 0
        self.frames_lost = 0
        self.bad_frames = 0
        self.first_lost_t_s: float | None = None
        self._lost_now = False
        self._camera_ok = True
        self._target: tuple[float, float] | None = None
        self._cap = 0.0
        self._send_lock = threading.Lock()  # command() (the control step) and hold_now() (the e-stop)
        self.held = False  # after hold_now(): every command is "hold still"
        self.door_open = False
        self.lid_present = True
        self.box_present = True
        self.last_frame: np.ndarray | None = None
        self.last_result = None
        self._frame_buffers = None
        self._lost_fish_obs = [None] * self.n_fish
        self._lost_quality = [0.0] * self.n_fish
        # the link's capabilities (controller.robot.link.LinkCapabilities), declared, not probed
        self._tells_pose = link is not None and link.tells_camera_pose
        self._polls = link is not None
        self._odometry = link.fresh_odometry if link is not None else None
        self.gives_poses = bool(getattr(source, "gives_poses", False))
        self.has_camera = not self.gives_poses  # an outside tracker's poses: no frames of ours
        if self.gives_poses:  # an outside tracker (BioTracker): no background, no tracker of ours
            self.background = None
            self.tracker = None
            return
        if background is None:
            background = sample_background(source, tc.background_samples, settings.background_interval_s,
                                           self._timeout)
        h, w = background.shape[:2]
        for x, y in calibration.corners_px:
            if not (-0.5 <= x <= w + 0.5 and -0.5 <= y <= h + 0.5):
                raise HardwareError(f"tank corner ({x:g}, {y:g}) lies outside the {w}x{h} px camera frame")
        self.background = BackgroundModel(background, rate=tc.background_rate, stripes=tc.background_stripes)
        lengths = list(fish_lengths_cm) if fish_lengths_cm is not None else [cfg.guppy.body_length_cm] * self.n_fish
        if len(lengths) != self.n_fish:
            raise HardwareError(f"fish_lengths_cm has {len(lengths)} entries for {self.n_fish} fish")
        self.tracker = Tracker(tc, calibration, self.background, fish_lengths_cm=lengths,
                               robot_length_cm=cfg.robot.body_length_cm if self.has_robot else None,
                               dt_s=self.dt_s)
        self._labels = labels_cm

    @property
    def frame_buffers(self):
        """controller.world.World.frame_buffers: handed on to the camera (a source that can write into a
        given array does: the simulated camera, a video file; a live camera's frames are copied by the
        recorder)."""
        return self._frame_buffers

    @frame_buffers.setter
    def frame_buffers(self, value) -> None:
        self._frame_buffers = value
        if hasattr(self.source, "frame_buffers"):
            self.source.frame_buffers = value

    # -- events ---------------------------------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self.step_index * self.dt_s

    def _event(self, type_: str, text: str) -> None:
        if self.on_event is not None:
            self.on_event(Event(self.t_s, type_, text))

    def _lost(self, why: str) -> Observation:
        self.frames_lost += 1
        self._lost_now = True
        if self.first_lost_t_s is None:
            self.first_lost_t_s = self.t_s
        if self._camera_ok:
            self._camera_ok = False
            self._event("camera", f"frame lost ({why}); the robot holds still until frames are back")
        if self._tells_pose:
            self.link.camera_pose = None
        return Observation(self.t_s, list(self._lost_fish_obs), None, 0.0, None, None, list(self._lost_quality))

    # -- World ----------------------------------------------------------------------------------------
    def observe(self) -> Observation:
        if self._polls:
            self.link.poll()
        src = self.source
        status = src.status
        if status == "ended" or status.startswith("failed"):  # for good: do not wait on it again
            return self._lost(f"camera {status}")
        frame = src.read(self._timeout)  # "ok", or a camera being reopened ("reconnecting: ...")
        if frame is None:
            return self._lost(f"camera {src.status}" if src.status != "ok" else "no frame within the timeout")
        captured = getattr(frame, "captured_s", None)
        self._captured_s = captured if captured is not None else time.monotonic()
        if self.gives_poses:
            return self._observe_poses(frame)
        image = frame.image
        labels = None
        if self.frames == 0 and self._labels is not None:
            labels = self._labels
        try:
            res = self.tracker.update(image, frame.t_s, robot_prior_cm=self._robot_prior(), labels_cm=labels)
        except FrameError as err:
            self.bad_frames += 1
            return self._lost(f"bad frame: {err}")
        self.frames += 1
        self._lost_now = False
        if not self._camera_ok:
            self._camera_ok = True
            self._event("camera", f"frames are back after {self.frames_lost} lost")
        for text in res.events:
            self._event("tracking", text)
        self.last_frame, self.last_result = image, res
        if self._tells_pose:
            self.link.camera_pose = res.robot
        return Observation(self.t_s, list(res.fish), res.robot, quality=res.quality, truth_fish=None,
                           truth_robot=None, fish_quality=list(res.fish_quality))

    def _observe_poses(self, pf) -> Observation:
        """A PoseFrame of an outside tracker as this step's observation."""
        self.frames += 1
        self._lost_now = False
        if not self._camera_ok:
            self._camera_ok = True
            self._event("camera", f"poses are back after {self.frames_lost} lost")
        robot = pf.robot
        if robot is None and self.has_robot and self._odometry is not None:
            robot = self._odometry(self._odo_age)
        if not self.has_robot:
            robot = None
        if self._tells_pose:
            self.link.camera_pose = robot
        fish = list(pf.fish[:self.n_fish]) + [None] * max(0, self.n_fish - len(pf.fish))
        fq = list(pf.fish_quality[:self.n_fish]) + [0.0] * max(0, self.n_fish - len(pf.fish_quality))
        return Observation(self.t_s, fish, robot, quality=float(pf.quality), truth_fish=None, truth_robot=None,
                           fish_quality=fq)

    def _robot_prior(self) -> tuple[float, float] | None:
        if not self.has_robot:
            return None
        if self._odometry is not None:
            p = self._odometry(self._odo_age)
            if p is not None:
                return (p.x_cm, p.y_cm)
        if self._target is None:
            return None
        t = self.tracker.targets[-1]
        if not t.active:
            return None
        dx, dy = self._target[0] - t.x, self._target[1] - t.y
        d = math.hypot(dx, dy)
        if d < 1e-9:
            return (t.x, t.y)
        step = min(d, self._cap * self.dt_s)
        px, py = t.x + dx / d * step, t.y + dy / d * step
        cx, cy = t.x + t.vx * self.dt_s, t.y + t.vy * self.dt_s
        return (0.5 * (px + cx), 0.5 * (py + cy))

    def command(self, target_cm: tuple[float, float] | None, speed_cap_cm_s: float) -> None:
        if self.link is None:
            return
        if self._lost_now or self.held:  # no frame this step (or an e-stop): the robot holds still
            target_cm, speed_cap_cm_s = None, (0.0 if self.held else speed_cap_cm_s)
        self._target = target_cm
        self._cap = speed_cap_cm_s
        with self._send_lock:
            self.link.send(target_cm, speed_cap_cm_s)
        if self._captured_s is not None:  # frame captured -> command handed to the link
            self.latency_s = time.monotonic() - self._captured_s
            self._latencies.append(self.latency_s)
            self._captured_s = None

    def hold_now(self) -> None:
        """Emergency stop, from any thread: send "stop and hold" (no target, speed 0) at once, and hold
        in every later step."""
        self.held = True
        if self.link is not None:
            with self._send_lock:
                self.link.send(None, 0.0)

    def link_state(self, connected_within_s: float = 1.0) -> LinkState | None:
        """The robot link as the live page shows it: address, connected (an odometry report within
        ``connected_within_s``), age of the last report, round trip (s); None without a link."""
        link = self.link
        if link is None:
            return None
        age = link.report_age_s()
        return LinkState(address=link.address_text, connected=age is not None and age <= connected_within_s,
                         last_report_age_s=None if age is None else round(age, 3), rtt_s=link.last_rtt_s,
                         datagrams_sent=link.sent, held=self.held)

    def tracking_state(self) -> TrackingState:
        """Tracking quality for the live page: frames, frames lost, targets now predicted (not seen)
        and the identity confidence (the lowest per-fish quality of the last frame, 0..1)."""
        res = self.last_result
        predicted = None
        if self.tracker is not None:
            predicted = sum(1 for t in self.tracker.targets if t.active and t.missed > 0)
        fq = list(res.fish_quality) if res is not None else []
        return TrackingState(frames=self.frames, frames_lost=self.frames_lost, predicted=predicted,
                             identity_confidence=round(min(fq), 3) if fq else None,
                             quality=None if res is None else round(float(res.quality), 3), lost_now=self._lost_now)

    def latency(self) -> Latency:
        """Median and 99th percentile (s) of the last ``latency_window`` end-to-end latencies."""
        if not self._latencies:
            return Latency(0, None, None)
        a = np.fromiter(self._latencies, float)
        return Latency(int(a.size), float(np.median(a)), float(np.percentile(a, 99)))

    def advance(self) -> None:
        self.step_index += 1  # the real world moves on by itself; observe() waits for its next frame

    def set_door_open(self, is_open: bool) -> None:
        self.door_open = bool(is_open)  # done by hand at the tank (the prompt's acknowledgement)

    def remove_lid(self) -> None:
        self.lid_present = False

    def remove_box(self) -> None:
        self.box_present = False
        self.lid_present = False

    def stats(self) -> dict:
        """Camera and link counters (frames, frames lost, camera status, datagrams ...)."""
        out = {
            "frames": self.frames,
            "frames_lost": self.frames_lost,
            "bad_frames": self.bad_frames,
            "first_lost_t_s": self.first_lost_t_s,
            "camera_status": self.source.status,
            "full_frame_searches": self.tracker.full_frames if self.tracker is not None else 0,
            **self.latency().to_json(),
        }
        source_stats = getattr(self.source, "stats", None)
        if callable(source_stats):
            out.update(source_stats())
        if self.source.reconnects is not None:  # a source that reopens its camera (FrameSource.reconnects)
            out["camera_reconnects"] = self.source.reconnects
        if self.link is not None:
            out.update(self.link.stats())
        return out

    def close(self) -> None:
        if self.link is not None:
            self.link.close()  # the UDP link sends a last "hold still"
        self.source.close()
