"""The recorder: a trial's camera frames into a video file, encoded in a thread of its own.

The control step hands each frame over with :meth:`VideoRecorder.offer`, which never waits: the frame
(the camera's array, not copied: the renderer and the camera sources give a new array each frame) goes
into a bounded queue, or, when the encoder has fallen behind and the queue is full, it is dropped and
counted. The encoder thread (PyAV/FFmpeg: the array is wrapped, not copied, and the conversion and the
codec run with the GIL released) converts grey to YUV 4:2:0, encodes, muxes and appends the frame's time to the times file. A disk that refuses the video
stops the recording (``stopped`` says why), never the trial. docs/video.md.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from fractions import Fraction
from pathlib import Path

import numpy as np

from controller.video.files import VideoFiles
from controller.video.settings import CODECS, VideoSettings

TIME_BASE = Fraction(1, 1000)  # the video's timestamps: milliseconds of the track file's clock
_END = None


class VideoRecorder:
    """Records frames of ``width_px`` x ``height_px`` (grey uint8) beside the track at ``track_path``.

    ``corners_px`` and ``background`` (the tracker's starting background) are stored with it for a
    later re-tracking (controller/video/retrack.py); ``extra`` goes into the description (body lengths ...).
    Thread use: :meth:`offer` from the control step's thread, :meth:`close` once at the end (any thread).
    """

    def __init__(self, track_path: str | Path, settings: VideoSettings, *, width_px: int, height_px: int,
                 fps: float, corners_px=None, background: np.ndarray | None = None, extra: dict | None = None) -> None:
        import av

        self.settings = settings
        self.files = VideoFiles(Path(track_path))
        self.path = self.files.video_for(settings.codec)
        self.width, self.height, self.fps = int(width_px), int(height_px), float(fps)
        self.dropped = 0  # frames offered while the queue was full
        self.frames = 0  # frames encoded (written by the encoder thread)
        self.encode_s: list[float] = []  # the encoder's time per frame (benchmarks/bench_video.py)
        self.stopped: str | None = None  # why the recording stopped before the trial's end
        self._queue: queue.Queue = queue.Queue(maxsize=settings.queue_frames)
        self._closed = False
        self._last_t: float | None = None
        encoder, _, muxer_options = CODECS[settings.codec]
        self.meta = {
            "format": "tankside video 1", "codec": settings.codec, "encoder": encoder, "quality": settings.quality,
            "fps": self.fps, "width": self.width, "height": self.height, "time_base": "1/1000",
            "video": self.path.name, "corners_px": [list(map(float, c)) for c in corners_px] if corners_px else None,
            "background": self.files.background.name if background is not None else None,
            "pyav": av.__version__, "finished": False, **(extra or {}),
        }
        self.files.meta.write_text(json.dumps(self.meta, indent=1))
        if background is not None:
            import cv2

            cv2.imwrite(str(self.files.background), np.asarray(background, np.uint8))
        self._times = open(self.files.times, "w", buffering=1)  # noqa: SIM115 - closed by the encoder thread
        self._out = av.open(str(self.path), "w", options=muxer_options)
        gop = max(1, round(settings.keyframe_s * self.fps))
        if settings.codec == "h264":
            options = {"preset": "ultrafast", "tune": "zerolatency", "crf": str(settings.quality)}
        else:
            options = {"deadline": "realtime", "cpu-used": "8", "crf": str(settings.quality), "b": "0", "row-mt": "1"}
        stream = self._out.add_stream(encoder, rate=round(self.fps), options=options)
        stream.width, stream.height, stream.pix_fmt = self.width, self.height, "yuv420p"
        stream.gop_size = gop
        stream.codec_context.time_base = TIME_BASE
        stream.codec_context.thread_count = 1  # one core: the control loop keeps the other
        self._stream = stream
        self._thread = threading.Thread(target=self._encode_loop, daemon=True, name="tankside-video")
        self._thread.start()

    # -- the control step's side ------------------------------------------------------------------
    def offer(self, frame: np.ndarray | None, t_s: float) -> bool:
        """Hand a frame over without waiting; False if it was dropped (queue full) or recording stopped."""
        if frame is None or self._closed or self.stopped is not None:
            return False
        try:
            self._queue.put_nowait((frame, t_s))
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def state(self) -> dict:
        """For the tank's health: recording or stopped (and why), frames encoded and dropped."""
        return {"recording": self.stopped is None and not self._closed, "frames": self.frames,
                "dropped": self.dropped, "stopped": self.stopped}

    # -- the encoder thread -----------------------------------------------------------------------
    def _encode_loop(self) -> None:
        import av

        perf = time.perf_counter
        while True:
            item = self._queue.get()
            if item is _END:
                break
            if self.stopped is not None:
                continue  # drain: the file has stopped
            frame, t_s = item
            t0 = perf()
            try:
                # wraps the camera's array without a copy (the GIL is held only for microseconds; the
                # conversion to YUV and the encoding run without it)
                vf = av.VideoFrame.from_numpy_buffer(np.ascontiguousarray(frame), format="gray")
                pts = round(t_s / TIME_BASE)
                if self._last_t is not None and pts <= self._last_t:
                    continue  # a frame time that does not advance (a repeated frame) is not written
                vf.pts, vf.time_base = pts, TIME_BASE
                for packet in self._stream.encode(vf):
                    self._out.mux(packet)
                self._last_t = pts
                self.frames += 1
                self._times.write(f"{t_s:.4f} {self.dropped}\n")
            except (OSError, av.FFmpegError, ValueError) as err:
                self._stop(f"the video stopped at t = {t_s:.1f} s: {err}")
            self.encode_s.append(perf() - t0)

    def _stop(self, why: str) -> None:
        self.stopped = why

    def close(self) -> dict:
        """Encode what is queued, close the file, finish its description; returns it."""
        if self._closed:
            return self.meta
        self._closed = True
        self._queue.put(_END)
        self._thread.join()
        try:
            if self.stopped is None:
                for packet in self._stream.encode():
                    self._out.mux(packet)
            self._out.close()
        except Exception as err:  # noqa: BLE001 - a full disk at the very end: the frames before stay
            self.stopped = self.stopped or f"the video could not be closed: {err}"
        try:
            self._times.close()
        except OSError:
            pass
        self.meta.update(frames=self.frames, dropped=self.dropped, finished=True, stopped=self.stopped)
        try:
            self.files.meta.write_text(json.dumps(self.meta, indent=1))
        except OSError as err:
            self.stopped = self.stopped or f"the video's description could not be written: {err}"
        return self.meta
