"""The trial's video: the camera's frames recorded beside the track file (recorder.py, off the control
loop), their index on the track file's clock (files.py), and a later re-tracking (retrack.py).
docs/video.md describes the files, the formats and the sizes."""

from controller.video.files import VideoBroken, VideoFiles, VideoIndex, VideoMissing, read_index
from controller.video.recorder import VideoRecorder
from controller.video.settings import CODECS, VideoSettings, expected_video_bytes

__all__ = ["CODECS", "VideoBroken", "VideoFiles", "VideoIndex", "VideoMissing", "VideoRecorder", "VideoSettings",
           "expected_video_bytes", "read_index"]
