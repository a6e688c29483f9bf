"""A trial's video files beside its track file, and the video's index on the track file's clock.

For the track ``tracks/trial-00007-competent.hdf5`` the recorder writes

    trial-00007-competent.mp4              the frames (h264, fragmented MP4; or .webm with vp9)
    trial-00007-competent.video.json       codec, fps, size, the tank's corners (px), the fish's body lengths;
                                           at the end: frames, dropped, finished (and why it stopped early)
    trial-00007-competent.video-t.txt      one line per encoded frame: its t_s on the track's clock and the
                                           frames dropped so far (appended as the frames are encoded)
    trial-00007-competent.background.png   the background the live tracker started from

The video's own timestamps are the track's: frame i is shown at ``t_s[i] - t_s[0]`` seconds of the
video (millisecond time base; a dropped frame leaves a gap, the next one keeps its time).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from controller.video.settings import CODECS

META_SUFFIX = ".video.json"
TIMES_SUFFIX = ".video-t.txt"
BACKGROUND_SUFFIX = ".background.png"


class VideoMissing(LookupError):
    """The trial has no video (recording was off, or the tank was not tracked from a camera)."""


class VideoBroken(ValueError):
    """The video's files are there but cannot be read."""


@dataclass(frozen=True)
class VideoFiles:
    """The paths of one trial's video files, derived from its track file's path."""

    track: Path

    def _with(self, suffix: str) -> Path:
        return self.track.with_name(self.track.stem + suffix)

    def video_for(self, codec: str) -> Path:
        return self._with(CODECS[codec][1])

    @property
    def meta(self) -> Path:
        return self._with(META_SUFFIX)

    @property
    def times(self) -> Path:
        return self._with(TIMES_SUFFIX)

    @property
    def background(self) -> Path:
        return self._with(BACKGROUND_SUFFIX)

    @property
    def video(self) -> Path | None:
        """The video file (None: there is none)."""
        for _, suffix, _ in CODECS.values():
            p = self._with(suffix)
            if p.is_file():
                return p
        return None

    def exists(self) -> bool:
        return self.meta.is_file() and self.video is not None

    def all(self) -> list[Path]:
        return [p for p in (self.video, self.meta, self.times, self.background) if p is not None and p.is_file()]


@dataclass(frozen=True)
class VideoIndex:
    """``t_s[i]``: frame i's time on the track file's clock (s); ``dropped``: frames the encoder could
    not take in time; ``finished``: the recorder closed the file (False after a crash: then ``frames``
    counts the frames the file holds)."""

    fps: float
    frames: int
    dropped: int
    t_s: list[float]
    finished: bool
    meta: dict

    def as_json(self) -> dict:
        return {"fps": self.fps, "frames": self.frames, "dropped": self.dropped, "t_s": self.t_s,
                "finished": self.finished, "codec": self.meta.get("codec"), "width": self.meta.get("width"),
                "height": self.meta.get("height"), "corners_px": self.meta.get("corners_px"),
                "stopped": self.meta.get("stopped")}


def read_times(path: Path) -> tuple[list[float], int]:
    """The times file: t_s per encoded frame, and the frames dropped by the last line (a torn last line
    after a crash is left out)."""
    t_s: list[float] = []
    dropped = 0
    try:
        text = path.read_text()
    except FileNotFoundError:
        return t_s, dropped
    for line in text.splitlines():
        parts = line.split()
        if len(parts) != 2:
            continue
        try:
            t, d = float(parts[0]), int(parts[1])
        except ValueError:
            continue
        t_s.append(t)
        dropped = d
    return t_s, dropped


def count_packets(video: Path) -> int:
    """Frames the file holds (its packets, without decoding them); raises VideoBroken."""
    import av

    try:
        with av.open(str(video)) as c:
            if not c.streams.video:
                raise VideoBroken(f"{video.name} holds no video stream")
            return sum(1 for p in c.demux(c.streams.video[0]) if p.size > 0)
    except av.FFmpegError as err:
        raise VideoBroken(f"{video.name} cannot be read: {err}") from None


def read_index(track_path: str | Path, *, repair: bool = True) -> VideoIndex:
    """The video index of the trial whose track is ``track_path``. Raises VideoMissing (no video) or
    VideoBroken (unreadable). A video left unfinished by a crash is counted from the file (the times of
    the frames that did not reach it are left out) and, with ``repair``, its description is finished so
    that the next read is quick."""
    files = VideoFiles(Path(track_path))
    if not files.meta.is_file():
        raise VideoMissing("the trial has no video (recording was off, or its tank is not tracked from a camera)")
    try:
        meta = json.loads(files.meta.read_text())
    except (OSError, ValueError) as err:
        raise VideoBroken(f"{files.meta.name} cannot be read: {err}") from None
    video = files.video
    if video is None:
        raise VideoBroken(f"the video file of {files.track.stem} is missing")
    t_s, dropped = read_times(files.times)
    if meta.get("finished"):
        n = int(meta.get("frames", len(t_s)))
        dropped = int(meta.get("dropped", dropped))
    else:
        n = min(count_packets(video), len(t_s))
        if repair:
            meta = {**meta, "frames": n, "dropped": dropped, "finished": True,
                    "stopped": meta.get("stopped") or "the recording ended without closing (the service or worker "
                                                      "was killed); frames counted from the file"}
            try:
                files.meta.write_text(json.dumps(meta, indent=1))
            except OSError:
                pass
    t_s = t_s[:n]
    return VideoIndex(fps=float(meta.get("fps", 25.0)), frames=len(t_s), dropped=dropped, t_s=t_s,
                      finished=bool(meta.get("finished")), meta=meta)
