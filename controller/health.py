"""The tank's health besides the step, as the live page shows it (docs/api.md, "Live messages": ``health``):
the robot link, the end-to-end latency and the tracking quality. A world answers with these records
(controller/world.py: ``link_state()``, ``latency()``, ``tracking_state()``); the worker sends them inside
:class:`controller.messages.TankHealth`. Times in s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from controller.video.recorder import VideoState

POOR_QUALITY = 0.5  # below this tracking quality or identity confidence the live page warns


@dataclass(slots=True, frozen=True)
class LinkState:
    """The robot link: its address, connected (an odometry report within the world's window), the age of
    the last report and the round trip (s), datagrams sent, and whether the robot is held (e-stop)."""

    address: str | None
    connected: bool
    last_report_age_s: float | None
    rtt_s: float | None
    datagrams_sent: int | None
    held: bool

    def to_json(self) -> dict:
        return asdict(self)


@dataclass(slots=True, frozen=True)
class Latency:
    """End-to-end latency (frame captured -> command sent) over the last ``n`` steps: median and 99th
    percentile (s; None before the first)."""

    n: int
    median_s: float | None
    p99_s: float | None

    def to_json(self) -> dict:
        return {"latency_n": self.n, "latency_median_s": self.median_s, "latency_p99_s": self.p99_s}


@dataclass(slots=True, frozen=True)
class TrackingState:
    """The tracking's counters: frames, frames lost, targets now predicted (not seen; None where the tracker
    does not say), the identity confidence (the lowest per-fish quality of the last frame, 0..1), the last
    frame's quality, and whether the last frame was lost."""

    frames: int
    frames_lost: int
    predicted: int | None
    identity_confidence: float | None
    quality: float | None
    lost_now: bool

    @property
    def poor(self) -> bool:
        """The live page warns: frames are being lost, or a pose is only predicted or barely certain."""
        q, ident = self.quality, self.identity_confidence
        return self.lost_now or (q is not None and q < POOR_QUALITY) or (ident is not None and ident < POOR_QUALITY)

    def to_json(self, video: VideoState | None = None) -> dict:
        """With ``poor``, and the video recorder's state when the trial records one (docs/video.md)."""
        out = {**asdict(self), "poor": self.poor}
        if video is not None:
            out["video"] = video
        return out
