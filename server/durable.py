"""Database writes that must not be lost: one thread performs them in the order they were handed over and
retries a write the database refuses for a while (locked by another program, disk full, read-only
file) until it is stored.

The trial's events, its end (status, end reason, summary) and the audit log go through it (server/tank/service.py,
server/access/audit.py). A write that fails for another reason (a bug, a constraint) is logged and dropped, so
one bad write cannot hold back the ones behind it.
"""

from __future__ import annotations

import logging
import queue
import threading
import time
from collections.abc import Callable
from concurrent.futures import Future

from sqlalchemy.exc import OperationalError

log = logging.getLogger("tankside.durable")

RETRY_FIRST_S = 0.1
RETRY_MAX_S = 2.0


def is_transient(err: BaseException) -> bool:
    """The database refused a write for a reason that passes: locked, busy, full disk, read-only, I/O."""
    if isinstance(err, OperationalError):
        return True
    return isinstance(err, OSError)


class DurableWriter:
    """An ordered queue of writes, retried until stored. ``submit`` returns a Future of the result."""

    def __init__(self, name: str = "tankside-db", retry_max_s: float = RETRY_MAX_S) -> None:
        self._queue: queue.Queue = queue.Queue()
        self._retry_max_s = retry_max_s
        self._closing = threading.Event()
        self.failing_since: float | None = None  # monotonic time of the first refused attempt of the current write
        self.last_error: str | None = None
        self.retries = 0
        self._thread = threading.Thread(target=self._run, daemon=True, name=name)
        self._thread.start()

    def submit(self, fn: Callable, *args, what: str = "a write", on_retry: Callable | None = None) -> Future:
        """Queue ``fn(*args)``; ``on_retry(err)`` is called after each refused attempt."""
        fut: Future = Future()
        self._queue.put((fn, args, what, on_retry, fut))
        return fut

    @property
    def pending(self) -> int:
        return self._queue.qsize()

    @property
    def failing(self) -> bool:
        return self.failing_since is not None

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            fn, args, what, on_retry, fut = item
            delay = RETRY_FIRST_S
            while True:
                try:
                    result = fn(*args)
                except Exception as err:  # noqa: BLE001
                    if is_transient(err):
                        first = str(err).splitlines()[0] if str(err) else type(err).__name__
                        if self.failing_since is None:
                            self.failing_since = time.monotonic()
                            log.warning("could not store %s (%s); retrying until the database answers", what, first)
                        self.last_error = first
                        self.retries += 1
                        if on_retry is not None:
                            try:
                                on_retry(err)
                            except Exception:  # noqa: BLE001
                                log.exception("retry callback of %s", what)
                        time.sleep(delay)
                        delay = min(self._retry_max_s, delay * 2)
                        continue
                    log.exception("could not store %s; dropped", what)
                    fut.set_exception(err)
                    break
                if self.failing_since is not None:
                    log.warning("stored %s after %.1f s of retries", what, time.monotonic() - self.failing_since)
                self.failing_since = None
                self.last_error = None
                fut.set_result(result)
                break

    def shutdown(self, timeout_s: float | None = None) -> bool:
        """Let the queued writes finish (up to ``timeout_s``); True if all were stored."""
        self._closing.set()
        self._queue.put(None)
        self._thread.join(timeout_s)
        return not self._thread.is_alive()
