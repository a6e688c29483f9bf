"""The trial worker: one process per trial, so that the control loop never shares a GIL with the service.

The service starts :func:`run_trial_worker` in a child process (server/trial_process.py, multiprocessing
"forkserver": the controller's modules are imported once, each trial forks in milliseconds) with a
:class:`TrialJob`. In the child, :class:`controller.pacing.PacedRunner` steps the trial in real time (or
faster in simulation); its callbacks send the typed messages of controller/messages.py over the pipe
(Started or Error first, then Telemetry, TracePoint, Event, Prompt, StepDurations, and Finish last). The
child's main thread hands the service's commands (Stop, Abort, Acknowledge) to the runner.
If the service dies (the pipe closes) the worker aborts the trial, which closes the track file cleanly.
"""

from __future__ import annotations

import signal
import threading
import time
import traceback
from dataclasses import dataclass, field

from controller.config import TanksideConfig
from controller.messages import (
    TRACE_INTERVAL_S,
    Abort,
    Acknowledge,
    EndReason,
    Error,
    Event,
    Finish,
    Prompt,
    Started,
    StepDurations,
    Stop,
    Telemetry,
    TracePoint,
    json_safe,
)
from controller.record import Stage

STEPS_EVERY_S = 0.5  # step durations are sent in batches, this often (wall time)


@dataclass(frozen=True)
class RealTank:
    """The real tank's set-up (controller.hardware.real_trial); the camera is opened by each trial."""

    camera: str
    tank_corners: str
    robot_udp: str
    background: str | None = None


@dataclass(frozen=True)
class TrialJob:
    """What the worker needs to run one trial. ``cfg``: the trial's validated configuration."""

    trial_id: int
    cfg: TanksideConfig
    mode: str
    seed: int
    track_path: str
    manual: bool  # prompts wait for acknowledgements from the API (else the simulated experimenter)
    speed: float  # times real time
    min_publish_s: float  # at least this much wall time between two Telemetry messages
    attrs: dict = field(default_factory=dict)  # stored with the track (trial id, experiment, fish tag ...)
    real: RealTank | None = None  # None: the simulated tank


def build_trial(job: TrialJob):
    """The TrialRun of a job: the simulated tank, or the real one. Prompts wait for acknowledgements
    when ``job.manual`` (always on the real tank)."""
    from controller.experimenter import ManualExperimenter

    experimenter = ManualExperimenter() if job.manual else None
    real = job.real
    if real is not None:
        from controller.hardware import real_trial

        return real_trial(job.cfg, job.mode, job.seed, job.track_path, camera=real.camera,
                          tank_corners=real.tank_corners, robot_udp=real.robot_udp,
                          experimenter=experimenter or ManualExperimenter(), background=real.background)
    from controller.loop import simulated_trial

    return simulated_trial(job.cfg, job.mode, job.seed, job.track_path, experimenter=experimenter)


def run_trial_worker(conn, job: TrialJob) -> None:
    """The child process's main function: build the trial, run it, report over ``conn``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the service, which stops the trial
    from controller.pacing import PacedRunner

    lock = threading.Lock()

    def send(msg) -> None:
        with lock:
            try:
                conn.send(msg)
            except (BrokenPipeError, EOFError, OSError):
                pass

    try:
        run = build_trial(job)
        for k, v in job.attrs.items():
            run.writer.set_attr(k, v)
    except ValueError as err:  # a bad set-up (controller.hardware.HardwareError ...): its one-line message
        send(Error(str(err).strip() or traceback.format_exc()))
        conn.close()
        return
    except Exception:
        send(Error(traceback.format_exc()))
        conn.close()
        return

    trial_id, mode = job.trial_id, job.mode
    min_publish_s = job.min_publish_s
    state = {"next_trace_t": -1.0, "next_publish": 0.0, "next_steps": 0.0, "sent_steps": 0}
    runner: PacedRunner

    def flush_steps(now: float) -> None:
        d = runner.step_durations_s
        n = len(d)
        if n > state["sent_steps"]:
            send(StepDurations(d[state["sent_steps"]:n]))
            state["sent_steps"] = n
        state["next_steps"] = now + STEPS_EVERY_S

    def on_record(rec) -> None:
        t = rec.t_s
        ended = rec.stage == Stage.ENDED
        if t >= state["next_trace_t"] or ended:
            state["next_trace_t"] = t + TRACE_INTERVAL_S - 1e-9
            send(TracePoint.from_record(rec))
        now = time.perf_counter()
        if now >= state["next_publish"] or ended:
            state["next_publish"] = now + min_publish_s
            send(Telemetry.from_record(rec, trial_id, mode))
        if now >= state["next_steps"]:
            flush_steps(now)

    def on_event(ev) -> None:
        send(Event.from_log(ev))
        if ev.type == "prompt":
            send(Prompt(ev.prompt, round(float(ev.t_s), 4)))

    def on_finish(summary, status) -> None:
        flush_steps(time.perf_counter())
        send(Finish(EndReason(status), run.end_detail, None if summary is None else json_safe(summary),
                    runner.error))

    runner = PacedRunner(run, speed=job.speed, on_record=on_record, on_event=on_event, on_finish=on_finish,
                         name=f"tankside-trial-{trial_id}")
    send(Started())
    runner.start()
    while runner.is_alive():
        try:
            if not conn.poll(0.05):
                continue
            cmd = conn.recv()
        except (EOFError, OSError):  # the service has gone: end the trial, keep the track readable
            runner.abort("the service stopped during the trial")
            break
        match cmd:
            case Stop(reason):
                runner.request_stop(reason)
            case Abort(reason):
                runner.abort(reason)
            case Acknowledge(kind):
                try:
                    runner.acknowledge(kind)
                except ValueError:
                    pass
    runner.join()
    conn.close()
