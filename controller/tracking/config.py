"""The tracker's configuration section ([tracking], controller.tracking). Part of
controller.config.TanksideConfig; the TOML keys are the fields.
"""

from __future__ import annotations

from pydantic import Field

from controller.config_section import Section


class TrackingConfig(Section):
    """The tracker (controller.tracking): background, detection, identities. Lengths in cm of the tank."""

    threshold: float = Field(35.0, gt=0, le=255, description="background minus frame, grey levels")
    min_area_cm2: float = Field(0.4, gt=0, description="smaller dark blobs are noise")
    max_area_cm2: float = Field(12.0, gt=0, description="larger dark blobs are not animals")
    detect_px_per_cm: float = Field(5.0, gt=0, description="full-frame detection runs subsampled to about this")
    roi_margin_cm: float = Field(2.0, gt=0, description="ROI half-size beyond half a body length")
    roi_mode: bool = Field(True, description="search around the predictions; full frame when a target is lost")
    max_missed_frames: int = Field(5, ge=0, description="a missed target is predicted this many frames, then lost")
    gate_cm: float = Field(6.0, gt=0, description="a blob farther than this from a prediction is not that target")
    velocity_gain: float = Field(0.5, gt=0, le=1, description="constant-velocity filter: velocity update gain")
    heading_min_speed_cm_s: float = Field(2.0, ge=0, description="slower motion says nothing about head and tail")
    heading_flip_frames: int = Field(3, ge=1, description="motion must contradict the heading this long to flip")
    split_iterations: int = Field(4, ge=1, description="k-lines iterations when splitting a merged blob")
    overlap_area_ratio: float = Field(
        0.85, gt=0, le=1, description="a merged blob smaller than this x the bodies' areas: they overlap"
    )
    background_samples: int = Field(25, ge=3, description="frames in the initial median background")
    background_rate: float = Field(0.05, ge=0, le=1, description="slow background update per stripe visit")
    background_stripes: int = Field(50, ge=1, description="each update visits one stripe of rows")
    background_every_frames: int = Field(5, ge=1, description="one stripe update every this many frames")
    identity_margin_cm: float = Field(0.5, ge=0, description="accuracy report: how much nearer another truth must be")
    identity_min_frames: int = Field(3, ge=1, description="accuracy report: a switch lasts at least this many frames")
