"""What the control loop sees and drives: the world behind one small interface.

A world is either simulated (controller.sim.world.SimulatedWorld: guppies and a differential-drive robot,
observed as true poses or through a rendered camera frame and the tracker) or the real tank (a camera and
the robot link). The loop (controller.loop) only ever talks to this interface.

Units: positions in cm (world frame, y up), headings in rad, speeds in cm/s, time in s.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from controller.health import Latency, LinkState, TrackingState


@dataclass(slots=True)
class Pose:
    x_cm: float
    y_cm: float
    heading_rad: float


@dataclass(slots=True)
class Observation:
    """One control step's view of the tank.

    ``fish`` has one entry per live fish, ``None`` where that fish is lost this step.
    ``robot`` is the replica's pose (None when lost, or when the world has no robot).
    ``quality`` is the tracking quality in [0, 1] (1.0 for ground truth).
    ``truth_fish`` / ``truth_robot`` carry the true poses in simulation (None on a real tank).
    """

    t_s: float
    fish: list[Pose | None]
    robot: Pose | None
    quality: float = 1.0
    truth_fish: list[Pose] | None = None
    truth_robot: Pose | None = None
    fish_quality: list[float] = field(default_factory=list)


class World(Protocol):
    """The tank as the control loop uses it. One call of ``advance`` is one control step (dt_s).

    Besides the step, a world declares what else it can tell (:data:`WORLD_CAPABILITIES`); every world
    has each of them, answering None (or False) where it has nothing to tell, so nobody probes for them:

    - ``provides_truth``: observations carry true poses (recorded under /tankside/truth);
    - ``has_camera``: it sees the tank through a camera of ours (``last_frame``, ``calibration``,
      ``tracker``, ``background``): a simulated tank tracked on its rendered camera, a real tank's camera;
      not a simulated tank tracked from its truth nor an outside tracker's poses;
    - ``last_frame``: the camera's latest picture (None without a camera, or before the first frame);
    - ``frame_buffers``: where the camera writes its next frame: None (the camera makes a new array each
      frame), or the video recorder (``frame_buffer()``: a slot of its ring, or None), set by
      controller.video.attach.record_video so that recording copies nothing in the step;
    - ``link_state()``: the robot link (connected, age of the last report, round trip), None without one;
    - ``latency()``: the end-to-end latency (frame captured -> command sent), None where nothing is timed;
    - ``tracking_state()``: the tracking's counters (frames, lost, predicted, identity confidence,
      quality, lost now), None where poses are the truth.
    """

    dt_s: float
    n_fish: int
    has_robot: bool
    provides_truth: bool
    has_camera: bool
    last_frame: object | None
    frame_buffers: object | None

    def observe(self) -> Observation:
        """The poses at the current step."""
        ...

    def command(self, target_cm: tuple[float, float] | None, speed_cap_cm_s: float) -> None:
        """The robot's next target (None: hold still) and its speed cap for this step."""
        ...

    def advance(self) -> None:
        """Let one control step pass (simulation integrates; a real tank waits for the next frame)."""
        ...

    def set_door_open(self, is_open: bool) -> None: ...

    def remove_lid(self) -> None: ...

    def remove_box(self) -> None: ...

    def close(self) -> None: ...

    def link_state(self) -> LinkState | None: ...

    def latency(self) -> Latency | None: ...

    def tracking_state(self) -> TrackingState | None: ...


# What a world tells besides the step (see World): every world has each of these.
WORLD_CAPABILITIES: tuple[str, ...] = ("provides_truth", "has_camera", "last_frame", "frame_buffers", "link_state",
                                       "latency", "tracking_state")
