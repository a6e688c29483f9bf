"""Settings of the real-tank edge: timeouts and limits of the camera and the robot link.

They are properties of the hardware set-up, not of the experiment (docs/method.md has none of them), so they live
here rather than in the frozen experiment configuration; every hardware class takes a
:class:`HardwareSettings` (defaults below) and copies the values it needs in ``__init__``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class HardwareSettings:
    # camera
    frame_timeout_s: float = 0.5
    """observe() waits at most this long for the next camera frame; then the step counts as lost."""
    camera_retry_s: float = 1.0
    """a live camera (device or URL) that failed is reopened every this many s; 0: never."""
    background_interval_s: float = 0.2
    """without an empty-tank image, the start-up background is the median of frames this far apart."""
    # a Basler camera (controller.hardware.basler); None: keep the camera's own value
    basler_exposure_us: float | None = None
    """exposure time in µs (a ``basler:SERIAL?exposure_us=...`` camera text overrides it)."""
    basler_gain_db: float | None = None
    """gain in dB."""
    basler_frame_rate_hz: float | None = None
    """acquisition frame rate in Hz (the camera then never delivers faster)."""
    # BioTracker as the pose source (controller.hardware.biotracker)
    biotracker_connect_timeout_s: float = 2.0
    """connecting to BioTracker's TCP port gives up after this long (then the trial start is refused)."""
    biotracker_robot_id: int | None = None
    """BioTracker's id of the replica's trajectory; None: the entity flagged T (isRobofish), else none."""
    biotracker_origin: str = "top_left"
    """where BioTracker's cm coordinates start: "top_left" (its rectified arena, y down) or "centre" (y up)."""
    # robot link
    max_datagram_bytes: int = 1024
    """longer datagrams from the robot are ignored (a command datagram is about 120 bytes)."""
    odometry_max_age_s: float = 0.2
    """an odometry report older than this is not used as the tracker's prior for the replica."""
    sent_history: int = 256
    """send times kept per link to measure the round trip of acknowledged commands."""
    # the robot's side (the emulator implements it; firmware must too)
    robot_watchdog_s: float = 0.5
    """the robot holds still when no command datagram arrived for this long."""


DEFAULT = HardwareSettings()
