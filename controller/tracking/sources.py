"""Frame sources: one small interface yielding (timestamp_s, image) for the tracker.

- :class:`SimulatedCamera`: renders a simulated world's true state (controller.sim.camera).
- :class:`VideoFileSource`: any file OpenCV reads; timestamps from the frame index and the file's rate.
- :class:`LiveCameraSource`: a camera through ``cv2.VideoCapture(device)``, read in a background thread so
  that :meth:`read` returns within its timeout whatever the device does.

``read()`` returns a :class:`Frame` or ``None``; after ``None`` the source's ``status`` says why
("ended" or "failed: ..."). Images are uint8 greyscale (colour frames are converted).
"""

from __future__ import annotations

import queue
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Protocol

import cv2
import numpy as np


class SourceError(RuntimeError):
    """A source that cannot start (file does not open, camera not there); the message says which."""


@dataclass(slots=True)
class Frame:
    t_s: float
    image: np.ndarray
    index: int
    captured_s: float | None = None
    """``time.monotonic()`` when the frame was captured, where the source knows it (live cameras, the robot
    emulator): the start of the end-to-end latency (frame captured to robot command sent)."""


class FrameSource(Protocol):
    status: str  # "ok", "ended" or "failed: <reason>"
    reconnects: int | None  # times the camera was reopened; None for a source that never reopens one

    def read(self, timeout_s: float | None = None) -> Frame | None: ...

    def close(self) -> None: ...

    def __iter__(self) -> Iterator[tuple[float, np.ndarray]]: ...


def to_grey(img: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """The grey picture of ``img``; written into ``out`` (and ``out`` returned) when given and of the
    picture's size (a slot of the video recorder's ring), else a new array or ``img`` itself."""
    fits = out is not None and out.shape == img.shape[:2] and out.dtype == np.uint8 and img.dtype == np.uint8
    if img.ndim == 3 and img.shape[2] != 1:
        code = cv2.COLOR_BGR2GRAY if img.shape[2] == 3 else cv2.COLOR_BGRA2GRAY
        return cv2.cvtColor(img, code, dst=out) if fits else cv2.cvtColor(img, code)
    grey = img[:, :, 0] if img.ndim == 3 else img
    if fits:
        np.copyto(out, grey)
        return out
    return grey


def next_buffer(frame_buffers) -> np.ndarray | None:
    """The array a source writes its next frame into: the video recorder's slot, or None (a new array)."""
    return frame_buffers.frame_buffer() if frame_buffers is not None else None


class FrameIteration:
    """``for t_s, image in source``: read() until the source ends or fails (gives None)."""

    reconnects: int | None = None  # FrameSource: a source that reopens its camera counts (ReconnectingCamera)
    # where the next frame goes (controller.world.World.frame_buffers): the sources that can write into a
    # given array use it (the simulated camera, a video file); the others make their own arrays, which the
    # recorder then copies
    frame_buffers = None

    def __iter__(self) -> Iterator[tuple[float, np.ndarray]]:
        while True:
            f = self.read()
            if f is None:
                return
            yield f.t_s, f.image


class SimulatedCamera(FrameIteration):
    """The top camera over a SimulatedWorld-like object: each read renders the world's current truth.

    The world is not advanced here (the control loop does that); ``max_frames`` ends the source.
    """

    def __init__(self, renderer, world, max_frames: int | None = None) -> None:
        from controller.sim.camera import entities_from_observation

        self._entities = entities_from_observation
        self.renderer = renderer
        self.world = world
        self.max_frames = max_frames
        self.index = 0
        self.status = "ok"

    def render_observation(self, obs) -> np.ndarray:
        ents, box = self._entities(obs, self.world)
        return self.renderer.render(ents, box, out=next_buffer(self.frame_buffers))

    def read(self, timeout_s: float | None = None) -> Frame | None:
        if self.status != "ok":
            return None
        if self.max_frames is not None and self.index >= self.max_frames:
            self.status = "ended"
            return None
        obs = self.world.observe()
        img = self.render_observation(obs)
        f = Frame(float(obs.t_s), img, self.index)
        self.index += 1
        return f

    def close(self) -> None:
        self.status = "ended"


class VideoFileSource(FrameIteration):
    """Frames of a video file. Raises SourceError if it does not open or holds no frame."""

    def __init__(self, path: str | Path, fps: float | None = None) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"video file not found: {self.path}")
        self.cap = cv2.VideoCapture(str(self.path))
        if not self.cap.isOpened():
            raise SourceError(f"cannot open video {self.path} (not a video OpenCV can read)")
        rate = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        self.fps = float(fps) if fps else (rate if 0 < rate < 1000 else 25.0)
        n = int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self.frame_count = n if n > 0 else None
        self.width = int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        self.height = int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        self.index = 0
        self.status = "ok"

    def read(self, timeout_s: float | None = None) -> Frame | None:
        if self.status != "ok":
            return None
        try:
            ok, img = self.cap.read()
        except cv2.error as err:  # a corrupt stream
            self.status = f"failed: {err}"
            return None
        if not ok or img is None:
            self.status = "ended"
            return None
        f = Frame(self.index / self.fps, to_grey(img, next_buffer(self.frame_buffers)), self.index)
        self.index += 1
        return f

    def sample(self, n: int) -> list[np.ndarray]:
        """Up to ``n`` frames spread evenly over the file (for the median background); rewinds after."""
        if not self.frame_count:
            return []
        idx = np.unique(np.linspace(0, self.frame_count - 1, max(1, n)).astype(int))
        out = []
        for i in idx:
            self.cap.set(cv2.CAP_PROP_POS_FRAMES, int(i))
            ok, img = self.cap.read()
            if ok and img is not None:
                out.append(to_grey(img))
        self.cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
        self.index = 0
        self.status = "ok"
        return out

    def close(self) -> None:
        self.cap.release()
        if self.status == "ok":
            self.status = "ended"


class LiveCameraSource(FrameIteration):
    """A live camera. A reader thread grabs frames into a one-slot queue (the newest wins);
    :meth:`read` waits at most ``timeout_s`` and then reports the camera as failed."""

    def __init__(self, device: int | str = 0, timeout_s: float = 1.0, capture=None) -> None:
        self.cap = capture if capture is not None else cv2.VideoCapture(device)
        if not self.cap.isOpened():
            raise SourceError(f"cannot open camera {device!r}")
        self.timeout_s = timeout_s
        self.status = "ok"
        self.index = 0
        self._q: queue.Queue = queue.Queue(maxsize=1)
        self._stop = threading.Event()
        self._t0: float | None = None
        self._thread = threading.Thread(target=self._run, name="camera-reader", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        import time

        while not self._stop.is_set():
            ok, img = self.cap.read()
            now = time.monotonic()
            item = (now, to_grey(img)) if ok and img is not None else None
            try:
                self._q.get_nowait()  # drop the stale frame
            except queue.Empty:
                pass
            self._q.put(item)
            if item is None:
                return

    def read(self, timeout_s: float | None = None) -> Frame | None:
        if self.status != "ok":
            return None
        try:
            item = self._q.get(timeout=self.timeout_s if timeout_s is None else timeout_s)
        except queue.Empty:
            self.status = "failed: no frame from the camera within the timeout"
            return None
        if item is None:
            self.status = "failed: the camera stopped delivering frames"
            return None
        t, img = item
        if self._t0 is None:
            self._t0 = t
        f = Frame(t - self._t0, img, self.index, t)
        self.index += 1
        return f

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.cap.release()
        if self.status == "ok":
            self.status = "ended"
