"""The service's side of a trial's worker process (server/tank/worker.py): start it, command it, read it.

Each trial runs in its own process, so the control loop never waits for the service's GIL. Processes
come from a multiprocessing fork server that has imported the controller once, so a trial starts in
milliseconds. The two ends speak the typed messages of controller/messages.py.
"""

from __future__ import annotations

import logging
import multiprocessing
import threading
from collections.abc import Iterator

from controller.messages import Command, EndReason, Error, Finish, Started, WorkerMessage
from server.tank.worker import TrialJob

log = logging.getLogger("tankside.tank")

WAIT_FOR_WORKER_S = 60.0  # a start waits this long for the worker to have built the trial
# Modules the fork server imports once, so that each trial's worker starts in milliseconds.
WORKER_PRELOAD = ["controller.loop", "controller.pacing", "controller.sim.world", "controller.behaviour",
                  "controller.tracks", "controller.analysis.summary", "controller.hardware.trial",
                  "controller.messages", "server.tank.worker"]
try:
    _mp = multiprocessing.get_context("forkserver")
    _mp.set_forkserver_preload(WORKER_PRELOAD)
except ValueError:  # no fork server on this platform (Windows): each trial's worker imports by itself
    _mp = multiprocessing.get_context("spawn")


class TrialNotBuilt(RuntimeError):
    """The worker could not build the trial (a camera that does not open ...); the message says why."""


def start_fork_server() -> None:
    """Start the fork server (it imports the controller once) before the first trial needs it."""
    if _mp.get_start_method() != "forkserver":
        return
    from multiprocessing import forkserver

    try:
        forkserver.ensure_running()
    except Exception:  # noqa: BLE001 - the first trial will start it, just more slowly
        log.exception("the fork server did not start")


_fork_server_asked = threading.Event()


def start_fork_server_in_background() -> None:
    """Start the fork server in a thread of its own, once per process: the service asks when a trial is queued
    (or is waiting in the queue at its start), so that a service that never runs a trial never imports the
    controller a second time (about 0.6 s of CPU), and a queued trial still starts in milliseconds."""
    if _fork_server_asked.is_set():
        return
    _fork_server_asked.set()
    threading.Thread(target=start_fork_server, daemon=True, name="tankside-forkserver").start()


class TrialProcess:
    """One trial's worker process. ``start`` returns once the trial is built (or raises TrialNotBuilt);
    then ``messages()`` yields what the worker reports, ending with its Finish."""

    def __init__(self, proc, conn, camera: bool = False) -> None:
        self._proc = proc
        self._conn = conn
        self.camera = camera  # the trial gives camera pictures (its Started)
        self._send_lock = threading.Lock()

    @classmethod
    def start(cls, job: TrialJob) -> TrialProcess:
        from server.tank.worker import run_trial_worker

        parent, child = _mp.Pipe()
        proc = _mp.Process(target=run_trial_worker, args=(child, job), name=f"tankside-trial-{job.trial_id}",
                           daemon=True)
        proc.start()
        child.close()
        if not parent.poll(WAIT_FOR_WORKER_S):
            proc.kill()
            raise TrialNotBuilt(f"the trial worker did not start within {WAIT_FOR_WORKER_S:.0f} s")
        try:
            msg = parent.recv()
        except EOFError:
            proc.join(5)
            raise TrialNotBuilt(f"the trial worker died while starting (exit code {proc.exitcode})") from None
        if isinstance(msg, Error):
            proc.join(5)
            raise TrialNotBuilt("the trial could not be built: " + msg.line)
        if not isinstance(msg, Started):
            proc.kill()
            raise TrialNotBuilt(f"the trial worker sent {type(msg).__name__} before it had started")
        return cls(proc, parent, camera=msg.camera)

    def command(self, cmd: Command) -> None:
        """Send a command (any thread); a worker that has ended already is no error."""
        with self._send_lock:
            try:
                self._conn.send(cmd)
            except (BrokenPipeError, OSError):
                pass

    def kill(self) -> None:
        """SIGKILL the worker (an abort it did not answer); ``messages`` then ends with a FAILED Finish."""
        try:
            self._proc.kill()
        except (OSError, ValueError, AttributeError):
            pass

    @property
    def pid(self) -> int | None:
        return self._proc.pid

    def messages(self) -> Iterator[WorkerMessage]:
        """The worker's messages until its Finish (one reader thread). A worker that dies without one
        yields a Finish with reason FAILED naming its exit code."""
        finished = False
        while True:
            try:
                msg = self._conn.recv()
            except (EOFError, OSError):
                break
            yield msg
            if isinstance(msg, Finish):
                finished = True
                break
        self._conn.close()
        self._proc.join(10)
        if not finished:
            yield Finish(EndReason.FAILED,
                         error=f"the trial worker ended unexpectedly (exit code {self._proc.exitcode})")
