"""The recorder: a trial's camera frames into a video file, encoded off the control loop.

The encoder runs in a process of its own (controller/video/encoder_process.py; the default) or in a
thread of this process (``encoder_in = "thread"``). To the process, frames go through a ring of
shared-memory slots (controller/video/slots.py): the camera writes the step's frame straight into the
slot :meth:`VideoRecorder.frame_buffer` hands out (the simulated renderer, a video file source), so the
step copies nothing; :meth:`VideoRecorder.offer` then tells the encoder the slot and the frame's time (one
short line on its pipe). A frame that lies elsewhere (a camera that cannot write into the ring) is
copied into a free slot. Neither ever waits: when every slot is still being encoded, the frame is
dropped and counted. The encoder converts grey to YUV 4:2:0, frees the slot, encodes, muxes and appends
the frame's time to the times file. A disk that refuses the video stops the recording (``stopped`` says
why), never the trial. docs/video.md.
"""

from __future__ import annotations

import json
import queue
import threading
import time
from fractions import Fraction
from pathlib import Path
from typing import TypedDict

import numpy as np

from controller.video.files import VideoFiles
from controller.video.settings import CODECS, VideoSettings
from controller.video.slots import FrameSlots

TIME_BASE = Fraction(1, 1000)  # the video's timestamps: milliseconds of the track file's clock
_END = None


def map_ring(name: str, size: int) -> np.ndarray:
    """The shared block ``name`` mapped as bytes, for as long as any array made from it lives: the camera's
    frames lie in it (``world.last_frame``, a live view's JPEG being made), so it is unmapped only when the
    last of them goes (SharedMemory.close would unmap it under them). POSIX shared memory: /dev/shm."""
    import mmap
    import os

    fd = os.open(f"/dev/shm/{name.lstrip('/')}", os.O_RDWR)
    try:
        ring = mmap.mmap(fd, size)
    finally:
        os.close(fd)
    return np.frombuffer(ring, np.uint8)


class VideoState(TypedDict):
    """The recorder's state for the tank's health (docs/video.md): whether it records, the frames
    encoded and dropped, and why it stopped (None while it records or after a normal end)."""

    recording: bool
    frames: int
    dropped: int
    stopped: str | None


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
        self._proc = None
        if settings.encoder_in == "process":
            self._start_process(encoder, muxer_options)
            return
        self._times = open(self.files.times, "w", buffering=1)  # noqa: SIM115 - closed by the encoder thread
        self._out = av.open(str(self.path), "w", options=muxer_options)
        gop = max(1, round(settings.keyframe_s * self.fps))
        stream = self._out.add_stream(encoder, rate=round(self.fps), options=self._codec_options())
        stream.width, stream.height, stream.pix_fmt = self.width, self.height, "yuv420p"
        stream.gop_size = gop
        stream.codec_context.time_base = TIME_BASE
        stream.codec_context.thread_count = 1  # one core: the control loop keeps the other
        self._stream = stream
        self._thread = threading.Thread(target=self._encode_loop, daemon=True, name="tankside-video")
        self._thread.start()

    def _codec_options(self) -> dict:
        """The encoder's options (the encoder thread's and the encoder process's): fast, one frame in, one out."""
        if self.settings.codec == "h264":
            return {"preset": "ultrafast", "tune": "zerolatency", "crf": str(self.settings.quality)}
        return {"deadline": "realtime", "cpu-used": "8", "crf": str(self.settings.quality), "b": "0", "row-mt": "1"}

    def _start_process(self, encoder: str, muxer_options: dict) -> None:
        """The encoder in its own process (controller/video/encoder_process.py), frames through shared memory."""
        import os
        import subprocess
        import sys
        from multiprocessing import resource_tracker, shared_memory

        n = self.settings.queue_frames
        self._shm = shared_memory.SharedMemory(create=True, size=n * self.width * self.height)
        try:  # the encoder process unlinks the name once attached; nobody else must
            resource_tracker.unregister(self._shm._name, "shared_memory")  # noqa: SLF001
        except (KeyError, AttributeError):
            pass
        self._slots = map_ring(self._shm.name, n * self.width * self.height).reshape(n, self.height, self.width)
        self._shm.close()  # its own mapping only; the ring's stays while any frame drawn into it is referenced
        self._ring = FrameSlots(n)
        self._handed_out: np.ndarray | None = None  # the view of the slot handed out to the camera
        spec = {"shm": self._shm.name, "width": self.width, "height": self.height, "slots": n,
                "path": str(self.path), "times": str(self.files.times), "encoder": encoder,
                "muxer_options": muxer_options, "options": self._codec_options(), "rate": round(self.fps),
                "gop": max(1, round(self.settings.keyframe_s * self.fps))}
        self._proc = subprocess.Popen([sys.executable, "-m", "controller.video.encoder_process", json.dumps(spec)],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE, bufsize=0)
        first = self._proc.stdout.readline()  # "ready": the file is open (before the trial's first step)
        if first.strip() != b"ready":
            self._proc.kill()
            self._proc.wait()
            try:
                self._shm.unlink()
            except FileNotFoundError:
                pass
            raise ValueError(f"the video encoder did not start (it said {first[:200]!r}); record_video false runs the tank without video")
        os.set_blocking(self._proc.stdout.fileno(), False)
        self._pending = b""
        self._done: int | None = None

    def _collect(self) -> None:
        """Read the encoder process's answers that have arrived (never waits)."""
        import os

        try:
            data = os.read(self._proc.stdout.fileno(), 65536)
        except BlockingIOError:
            return
        except OSError:
            data = b""
        if not data:
            return
        lines = (self._pending + data).split(b"\n")
        self._pending = lines.pop()
        for raw in lines:
            line = raw.decode(errors="replace")
            if line.startswith("free "):
                self._ring.freed(int(line[5:]))
            elif line.startswith("stopped "):
                self.stopped = self.stopped or line[8:]
            elif line.startswith("done "):
                self._done = int(line[5:])

    # -- the control step's side ------------------------------------------------------------------
    def frame_buffer(self) -> np.ndarray | None:
        """Where the camera writes the next frame (grey uint8, ``height`` x ``width``): a slot of the
        encoder's ring, the same one until the frame is offered. None when the frame cannot be recorded
        without a copy or a wait (the encoder in a thread, recording stopped, every slot being encoded):
        the camera then makes its own array, and a frame for which no slot was free is dropped."""
        if self._proc is None or self._closed or self.stopped is not None:
            return None
        self._collect()  # the slots the encoder has freed since (one non-blocking read)
        slot = self._ring.hand_out()
        if slot is None:
            self._handed_out = None
            return None
        if self._handed_out is None:
            self._handed_out = self._slots[slot]
        return self._handed_out

    def offer(self, frame: np.ndarray | None, t_s: float) -> bool:
        """Hand a frame over without waiting; False if it was dropped (queue full) or recording stopped."""
        if frame is None or self._closed or self.stopped is not None:
            return False
        if self._proc is not None:
            return self._offer_to_process(frame, t_s)
        try:
            self._queue.put_nowait((frame, t_s))
            return True
        except queue.Full:
            self.dropped += 1
            return False

    def _offer_to_process(self, frame: np.ndarray, t_s: float) -> bool:
        self._collect()  # freed slots, and whether the encoder has stopped (one non-blocking read)
        if self.stopped is not None:
            return False
        in_place = frame is self._handed_out and frame is not None
        slot = self._ring.take(in_place)
        self._handed_out = None
        if slot is None:  # every slot was being encoded when the camera asked: dropped, never waited for
            self.dropped += 1
            return False
        if not in_place:  # a camera that gave its own array: one memcpy (numpy releases the GIL for it)
            np.copyto(self._slots[slot], frame)
        try:
            self._proc.stdin.write(f"{slot} {t_s!r} {self.dropped}\n".encode())
        except OSError as err:  # the encoder process has gone
            self.stopped = self.stopped or f"the video encoder ended at t = {t_s:.1f} s: {err}"
            return False
        self.frames += 1
        return True

    def state(self) -> VideoState:
        """For the tank's health: recording or stopped (and why), frames encoded and dropped."""
        return VideoState(recording=self.stopped is None and not self._closed, frames=self.frames,
                          dropped=self.dropped, stopped=self.stopped)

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

    def _close_process(self) -> None:
        import os
        import subprocess

        try:
            self._proc.stdin.write(b"end\n")
            self._proc.stdin.close()
        except OSError:
            pass
        try:
            self._proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        os.set_blocking(self._proc.stdout.fileno(), True)
        rest = self._proc.stdout.read() or b""
        self._pending += rest
        self._pending += b"\n"
        os.set_blocking(self._proc.stdout.fileno(), False)
        self._collect_all()
        self._proc.stdout.close()
        self.frames = self._done if self._done is not None else self.frames
        if self._done is None:
            self.stopped = self.stopped or f"the video encoder ended with status {self._proc.returncode}"
        del self._slots  # the mapping goes with the last frame that lies in it (world.last_frame ...)
        self._handed_out = None

    def _collect_all(self) -> None:
        lines = self._pending.split(b"\n")
        self._pending = b""
        for raw in lines:
            line = raw.decode(errors="replace")
            if line.startswith("stopped "):
                self.stopped = self.stopped or line[8:]
            elif line.startswith("done "):
                self._done = int(line[5:])

    def close(self) -> dict:
        """Encode what is queued, close the file, finish its description; returns it."""
        if self._closed:
            return self.meta
        self._closed = True
        if self._proc is not None:
            self._close_process()
            return self._finish_meta()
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
        return self._finish_meta()

    def _finish_meta(self) -> dict:
        """The video's description, finished, written beside it (a failed write is said in ``stopped``)."""
        self.meta.update(frames=self.frames, dropped=self.dropped, finished=True, stopped=self.stopped)
        try:
            self.files.meta.write_text(json.dumps(self.meta, indent=1))
        except OSError as err:
            self.stopped = self.stopped or f"the video's description could not be written: {err}"
        return self.meta
