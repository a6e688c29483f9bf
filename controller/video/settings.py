"""A tank's video settings (its ``video`` object; ``record_video`` turns recording on or off) and the
disk space a trial's video is expected to take (docs/video.md, "Sizes")."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from controller.config_section import Section

# codec name -> (PyAV encoder, container suffix, muxer options). Both containers survive a SIGKILL: the
# fragmented MP4 is written one fragment per keyframe interval, Matroska/WebM cluster by cluster.
CODECS: dict[str, tuple[str, str, dict[str, str]]] = {
    "h264": ("libx264", ".mp4", {"movflags": "frag_keyframe+empty_moov+default_base_moof", "flush_packets": "1"}),
    "vp9": ("libvpx-vp9", ".webm", {"flush_packets": "1"}),
}

# Measured at 2040 x 2040 px on the rendered camera (benchmarks/bench_video.py): h264 at quality 28 writes
# ~4 kB per frame (58 MB per 10 minutes at 25 Hz). The disk check reserves the budget of the issue, 200 MB
# per 10 minutes at 2040 x 2040, scaled by the frame's pixels: well above what is written.
BUDGET_BYTES_PER_S_2040 = 200e6 / 600.0


class VideoSettings(Section):
    """How a camera trial's frames are encoded. ``quality``: the constant-rate factor (0 best .. 51
    worst; h264 28 and vp9 40 keep the tracker's poses, docs/video.md); ``keyframe_s``: a keyframe, and
    so a fragment of the file a crash cannot lose, this often; ``queue_frames``: frames waiting for the
    encoder at most (the slots of its shared-memory ring); a frame that finds none free is dropped and
    counted."""

    codec: Literal["h264", "vp9"] = "h264"
    quality: int = Field(default=28, ge=0, le=63)
    keyframe_s: float = Field(default=1.0, gt=0.0, le=2.0)
    queue_frames: int = Field(default=8, ge=1, le=250)
    encoder_in: Literal["process", "thread"] = "process"


def video_settings(value: dict | None) -> VideoSettings:
    """A tank's ``video`` object as settings; raises ValueError naming the field and the reason."""
    from pydantic import ValidationError

    try:
        return VideoSettings(**(value or {}))
    except ValidationError as err:
        first = err.errors()[0]
        where = ".".join(str(p) for p in first["loc"])
        allowed = f" (one of {', '.join(CODECS)})" if where == "codec" else ""
        raise ValueError(f"video.{where}: {first['msg']}{allowed}") from None


def expected_video_bytes(duration_s: float, width_px: int, height_px: int) -> int:
    """The disk space reserved for a video of ``duration_s`` (the budget per second, scaled by pixels)."""
    return int(BUDGET_BYTES_PER_S_2040 * duration_s * (width_px * height_px) / (2040.0 * 2040.0))
