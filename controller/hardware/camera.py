"""A live camera that comes back: reopened in the background when it fails (a cable pulled and put back,
an IP camera rebooting), so that a trial goes on with the robot holding still meanwhile.

:class:`ReconnectingCamera` wraps a FrameSource opener (e.g. ``lambda: LiveCameraSource(0)``). While the
camera is down ``read`` returns None at once and ``status`` is ``"reconnecting: <why>"`` (not ``ok``, not
failed: RealTankWorld keeps asking); a thread tries to open the camera again every ``retry_s``. Frame
times stay continuous across reopenings (one monotonic clock), so the tracker's velocities stay sane.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from controller.tracking.sources import FrameIteration


class ReconnectingCamera(FrameIteration):
    def __init__(self, opener: Callable[[], object], retry_s: float = 1.0, *, first=None,
                 clock=time.monotonic) -> None:
        self._opener = opener
        self.retry_s = float(retry_s)
        self._clock = clock
        self._t0 = clock()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.inner = first if first is not None else opener()
        self._offset: float | None = None
        self.status = "ok"
        self.reconnects = 0
        self.failures = 0
        self.last_failure: str | None = None
        self.index = 0

    def read(self, timeout_s: float | None = None):
        with self._lock:
            inner = self.inner
        if inner is None:
            return None
        f = inner.read(timeout_s)
        if f is None:
            self._down(f"camera {inner.status}")
            return None
        if self._offset is None:  # first frame of this opening: continue the clock
            self._offset = (self._clock() - self._t0) - f.t_s
        f.t_s += self._offset
        f.index = self.index
        self.index += 1
        return f

    def _down(self, why: str) -> None:
        with self._lock:
            inner, self.inner = self.inner, None
            self._offset = None
            self.failures += 1
            self.last_failure = why
            self.status = f"reconnecting: {why}"
        # a previous reconnect thread has finished its job (it set the inner source that just failed);
        # closing a stuck device can take seconds: done in the new thread, never in the control step
        self._thread = threading.Thread(target=self._reconnect, args=(inner,), name="camera-reconnect", daemon=True)
        self._thread.start()

    def _reconnect(self, old) -> None:
        try:
            old.close()
        except Exception:
            pass
        while not self._stop.wait(self.retry_s):
            try:
                src = self._opener()
            except Exception as err:  # still unplugged: try again
                with self._lock:
                    self.status = f"reconnecting: {self.last_failure} (retry: {err})"
                continue
            with self._lock:
                if self._stop.is_set():
                    src.close()
                    return
                self.inner = src
                self.reconnects += 1
                self.status = "ok"
            return

    def close(self) -> None:
        self._stop.set()
        with self._lock:
            inner, self.inner = self.inner, None
            if not self.status.startswith("failed"):
                self.status = "ended"
        if inner is not None:
            inner.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
