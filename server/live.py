"""The telemetry hub: fans the controller's messages out to every WebSocket client (docs/service.md).

Each client has its own bounded queue. Publishing never waits: when a client's queue is full its
oldest message is dropped, so a slow or stalled client loses only its own stale messages and never
slows the control loop or the other clients. Messages are encoded to JSON once, for all clients.
Message formats: docs/api.md ("Live stream").

Besides WebSocket clients, ``subscribers`` (callables taking each telemetry dict) are called on the
event loop for every telemetry message, e.g. the 3-D viewer's ``update``.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from collections.abc import Callable

log = logging.getLogger("tankside.live")

QUEUE_SIZE = 256
TRACE_KEYS = ("t_s", "trial_time_s", "stage", "phase", "carefulness", "avoidance_score", "follow_score",
              "fish_xy", "robot_xy")


def finite(x: float | None, ndigits: int = 4) -> float | None:
    """A JSON-safe number: NaN and infinities become None."""
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), ndigits)


def encode(msg: dict) -> str:
    return json.dumps(msg, separators=(",", ":"), allow_nan=False)


class LiveClient:
    """One WebSocket client's queue of encoded messages (drop-oldest when full)."""

    def __init__(self, maxsize: int = QUEUE_SIZE) -> None:
        self.queue: asyncio.Queue[str] = asyncio.Queue(maxsize)
        self.dropped = 0

    def offer(self, text: str) -> None:
        q = self.queue
        if q.full():
            try:
                q.get_nowait()
                self.dropped += 1
            except asyncio.QueueEmpty:  # pragma: no cover - single-threaded, cannot happen
                pass
        q.put_nowait(text)


class TelemetryHub:
    """Lives on the service's event loop; every method must be called from that loop."""

    def __init__(self, queue_size: int = QUEUE_SIZE) -> None:
        self.queue_size = queue_size
        self.clients: set[LiveClient] = set()
        self.subscribers: list[Callable[[dict], None]] = []
        self.last: dict | None = None
        self.trace: dict[str, list] = {k: [] for k in TRACE_KEYS}
        self.published = 0

    # -- clients ---------------------------------------------------------------------------------
    def connect(self) -> LiveClient:
        c = LiveClient(self.queue_size)
        self.clients.add(c)
        return c

    def disconnect(self, client: LiveClient) -> None:
        self.clients.discard(client)

    # -- publishing --------------------------------------------------------------------------------
    def publish(self, msg: dict) -> None:
        text = encode(msg)
        for c in self.clients:
            c.offer(text)
        self.published += 1

    def publish_telemetry(self, tel: dict) -> None:
        self.last = tel
        self.publish(tel)
        for fn in self.subscribers:
            try:
                fn(tel)
            except Exception:  # a broken subscriber must not break the stream
                log.exception("telemetry subscriber %r failed", fn)

    # -- the running trial's trace (<= 5 Hz of trial time) -----------------------------------------
    def reset_trace(self) -> None:
        self.trace = {k: [] for k in TRACE_KEYS}
        self.last = None

    def add_trace_point(self, point: tuple) -> None:
        for k, v in zip(TRACE_KEYS, point):
            self.trace[k].append(v)

    def trace_copy(self) -> dict[str, list]:
        return {k: list(v) for k, v in self.trace.items()}
