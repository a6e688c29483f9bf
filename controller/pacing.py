"""The same control loop, paced: one thread steps a TrialRun every dt / speed seconds of wall time.

The service runs each trial in its own worker process (server/tank/worker.py), where :class:`PacedRunner`
steps it; the real tank's command line (controller/hardware/__main__.py) uses it too. The callbacks run
in this thread and only hand the records over (the worker sends them through a pipe), so whatever the
caller does meanwhile, it does not delay a control step.
"""

from __future__ import annotations

import threading
import time
import traceback
from collections.abc import Callable

from controller.loop import TrialRun
from controller.trial_log import Event, StepRow


def error_line(err: BaseException) -> str:
    """An exception in one line with its whole message (HDF5's messages, for one, span lines)."""
    return " ".join(f"{type(err).__name__}: {err}".split())


class PacedRunner(threading.Thread):
    """Steps ``run`` at ``speed`` times real time (speed 1: one step per ``run.dt_s`` of wall time).

    Callbacks run in this thread: ``on_record(StepRow)`` after every step, ``on_event(Event)`` for
    each new event, ``on_finish(summary | None, status)`` once at the end (status: completed, stopped,
    aborted or failed). ``step_durations_s`` holds the compute time of every step (for benchmarks).
    """

    def __init__(
        self,
        run: TrialRun,
        *,
        speed: float = 1.0,
        on_record: Callable[[StepRow], None] | None = None,
        on_event: Callable[[Event], None] | None = None,
        on_finish: Callable[[dict | None, str], None] | None = None,
        name: str = "tankside-trial",
    ) -> None:
        super().__init__(name=name, daemon=True)
        if speed <= 0:
            raise ValueError("speed must be positive")
        self.run_ = run
        self.speed = speed
        self.on_record = on_record
        self.on_event = on_event
        self.on_finish = on_finish
        self.step_durations_s: list[float] = []
        self.step_late_s: list[float] = []  # how much later than its schedule each step started (s)
        self.error: str | None = None  # the traceback, when the trial failed
        self.error_line: str | None = None  # the same in one line: the exception and its whole message
        self._wake = threading.Event()

    # requests from other threads
    def request_stop(self, reason: str = "stopped by the experimenter") -> None:
        self.run_.request_stop(reason)
        self._wake.set()

    def abort(self, reason: str = "aborted by the experimenter") -> None:
        self.run_.abort(reason)
        self._wake.set()

    def acknowledge(self, kind: str) -> None:
        self.run_.acknowledge(kind)

    def run(self) -> None:  # noqa: D401 - threading.Thread API
        run = self.run_
        period = run.dt_s / self.speed
        sent_events = 0
        summary = None
        status = "failed"
        t0 = time.perf_counter()
        k = 0
        try:
            while not run.done:
                start = time.perf_counter()
                self.step_late_s.append(max(0.0, start - (t0 + k * period)))
                rec = run.step()
                self.step_durations_s.append(time.perf_counter() - start)
                if self.on_event is not None:
                    while sent_events < len(run.events):
                        self.on_event(run.events[sent_events])
                        sent_events += 1
                if self.on_record is not None:
                    self.on_record(rec)
                k += 1
                delay = t0 + k * period - time.perf_counter()
                if delay > 0:
                    self._wake.wait(delay)
                    self._wake.clear()
                elif delay < -1.0:  # fell more than a second behind (machine suspended?): do not race
                    t0 = time.perf_counter() - k * period
            summary = run.finish()
            status = run.status
        except Exception as err:  # a failing trial must not take the service down; report it
            self.error = traceback.format_exc()
            self.error_line = error_line(err)
            status = "failed"
            try:
                run.writer.close()
            except Exception:
                pass
        if self.on_event is not None:
            while sent_events < len(run.events):
                self.on_event(run.events[sent_events])
                sent_events += 1
        if self.on_finish is not None:
            self.on_finish(summary, status)
