"""The telemetry hub: fans the controller's messages out to every WebSocket client (docs/service.md).

Each client has its own bounded queue. Publishing never waits: when a client's queue is full its
oldest message is dropped, so a slow or stalled client loses only its own stale messages and never
slows the control loop or the other clients. Messages are encoded to JSON once, for all clients.
The messages are the typed ones of controller/messages.py; their JSON: docs/api.md ("Live messages").

Besides WebSocket clients, ``subscribers`` (callables taking each telemetry dict) are called on the
event loop for every telemetry message (its JSON form), e.g. the 3-D viewer's ``update``; and
``trial_subscribers`` (callables taking the trial's JSON) for every change of a trial (started, ended ...),
e.g. the results cache (server/experiment_results.py).

Each tank has its own hub (``/ws/live?tank=NAME``: one tank's stream per page); what concerns the whole lab
goes to every page whatever tank it follows: ``lab_clients``, one set shared by the hubs of all tanks
(server/tank/registry.py), holds every client of every hub, and :meth:`TelemetryHub.publish_lab` offers a message
to all of them (the ``prompts`` message: the prompts waiting on a tank; the ``record`` message: a trial's
record or the queue changed, controller.messages.RecordChange).
"""

from __future__ import annotations

import asyncio
import json
import logging
from collections.abc import Callable

from controller.messages import TRACE_FIELDS, EventMessage, Prompt, RecordChange, Telemetry, TracePoint, TrialChanged

log = logging.getLogger("tankside.live")

QUEUE_SIZE = 256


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
        self.lab_clients: set[LiveClient] = set()  # every client of every tank's hub (shared, server/tank/registry.py)
        self.subscribers: list[Callable[[dict], None]] = []
        self.trial_subscribers: list[Callable[[dict], None]] = []
        self.last: dict | None = None
        self.trace: dict[str, list] = {k: [] for k in TRACE_FIELDS}
        self.published = 0

    # -- clients ---------------------------------------------------------------------------------
    def connect(self) -> LiveClient:
        c = LiveClient(self.queue_size)
        self.clients.add(c)
        self.lab_clients.add(c)
        return c

    def disconnect(self, client: LiveClient) -> None:
        self.clients.discard(client)
        self.lab_clients.discard(client)

    # -- publishing --------------------------------------------------------------------------------
    def publish(self, msg: dict) -> None:
        text = encode(msg)
        for c in self.clients:
            c.offer(text)
        self.published += 1

    def publish_lab(self, msg: dict) -> None:
        """To every client of every tank's hub (``lab_clients``), e.g. a tank's waiting prompts."""
        text = encode(msg)
        for c in list(self.lab_clients):
            c.offer(text)

    def publish_telemetry(self, tel: Telemetry) -> None:
        msg = tel.to_json()
        self.last = msg
        self.publish(msg)
        for fn in self.subscribers:
            try:
                fn(msg)
            except Exception:  # a broken subscriber must not break the stream
                log.exception("telemetry subscriber %r failed", fn)

    def publish_event(self, trial_id: int, ev: EventMessage) -> None:
        self.publish(ev.to_json(trial_id))

    def publish_note(self, trial: dict, ev: EventMessage) -> None:
        """A note stored for ``trial`` (its TrialPublic as JSON): an ``event`` message to this tank's pages
        (the trial's tank), a ``record`` message to every page of every tank."""
        self.publish_event(trial["id"], ev)
        self.publish_lab(RecordChange.of("note", trial, ev.text).to_json())

    def publish_prompt(self, trial_id: int, prompt: Prompt) -> None:
        self.publish(prompt.to_json(trial_id))

    def publish_trial(self, trial: dict, change: str = "trial", trial_ids: list[int] | None = None) -> None:
        """A trial changed (started, ended ...): ``trial`` is its TrialPublic as JSON. The ``trial`` message
        goes to this tank's pages, a ``record`` message to every page of every tank (``change``: ``queue``
        for a trial taken off the queue, with ``trial_ids`` the trials whose mode changed with it)."""
        self.publish(TrialChanged(trial).to_json())
        self.publish_lab(RecordChange.of(change, trial, trial_ids=trial_ids).to_json())
        for fn in self.trial_subscribers:
            try:
                fn(trial)
            except Exception:  # a broken subscriber must not break the stream
                log.exception("trial subscriber %r failed", fn)

    # -- the running trial's trace (<= 5 Hz of trial time) -----------------------------------------
    def reset_trace(self) -> None:
        self.trace = {k: [] for k in TRACE_FIELDS}
        self.last = None

    def add_trace_point(self, point: TracePoint) -> None:
        trace = self.trace
        for k in TRACE_FIELDS:
            trace[k].append(getattr(point, k))

    def trace_copy(self) -> dict[str, list]:
        return {k: list(v) for k, v in self.trace.items()}
