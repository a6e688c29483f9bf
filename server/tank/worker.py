"""The trial worker: one process per trial, so that the control loop never shares a GIL with the service.

The service starts :func:`run_trial_worker` in a child process (server/tank/trial_process.py, multiprocessing
"forkserver": the controller's modules are imported once, each trial forks in milliseconds) with a
:class:`TrialJob`. In the child, :class:`controller.pacing.PacedRunner` steps the trial in real time (or
faster in simulation); its callbacks send the typed messages of controller/messages.py over the pipe
(Started or Error first, then Telemetry, TracePoint, EventMessage, Prompt, NextPrompt, StepDurations, and Finish last). The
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
    CameraFrame,
    EmergencyStop,
    EndReason,
    Error,
    EventMessage,
    Finish,
    NextPrompt,
    Prompt,
    Started,
    StepDurations,
    Stop,
    TankHealth,
    Telemetry,
    TracePoint,
    json_safe,
)
from controller.trial_log import Stage

STEPS_EVERY_S = 0.5  # step durations (and the tank's health) are sent in batches, this often (wall time)
CAMERA_WIDTH_PX = 640  # the camera view's JPEG is at most this wide
CAMERA_JPEG_QUALITY = 70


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
    sim_camera: bool = False  # a simulated tank tracked through its rendered camera (simulate --camera)
    camera_fps: float = 4.0  # the camera view's JPEGs per second of wall time (0: none)
    video: object | None = None  # controller.video.VideoSettings: record the camera (None: no video)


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

    return simulated_trial(job.cfg, job.mode, job.seed, job.track_path, experimenter=experimenter,
                           camera=job.sim_camera, resolution=job.cfg.camera.resolution_px)


def tank_health(world, writer=None, run_video=None) -> TankHealth:
    """The robot link, the latency and the tracking quality of a trial's world, and the state of its
    track file's disk (``writer.storage_state()``) (read from another thread than the step's: plain
    attribute reads, no locks)."""
    link = world.link_state()  # the capabilities every World declares (controller/world.py)
    latency = world.latency()
    tracking = world.tracking_state()
    video = run_video.state() if tracking is not None and run_video is not None else None  # docs/video.md
    track = writer.storage_state() if writer is not None else None
    return TankHealth(link, latency, tracking, track, video)


def gives_pictures(world, camera_fps: float) -> bool:
    """The trial sends camera pictures (CameraFrame): its world has a camera (a real tank's, or a simulated
    tank's rendered one: ``last_frame``) and the camera view is on (``camera_fps`` > 0). A simulated tank
    tracked from its truth has none; neither has a real tank whose poses come from an outside tracker."""
    return camera_fps > 0 and world.has_camera


def camera_frame(world, t_s: float) -> CameraFrame | None:
    """The world's latest camera picture, scaled to at most CAMERA_WIDTH_PX and JPEG-encoded (None
    without a camera). cv2 releases the GIL while it scales and encodes, so the step is not held up."""
    image = world.last_frame
    if image is None:
        return None
    import cv2

    h, w = image.shape[:2]
    scale = min(1.0, CAMERA_WIDTH_PX / float(w))
    small = cv2.resize(image, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
    ok, buf = cv2.imencode(".jpg", small, [cv2.IMWRITE_JPEG_QUALITY, CAMERA_JPEG_QUALITY])
    if not ok:
        return None
    return CameraFrame(buf.tobytes(), int(w), int(h), small.shape[1] / float(w), round(float(t_s), 3))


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
        if job.video is not None:  # the camera's frames into a video beside the track (docs/video.md)
            from controller.video.attach import record_video

            record_video(run, job.video)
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
            send(StepDurations(d[state["sent_steps"]:n], runner.step_late_s[state["sent_steps"]:n]))
            state["sent_steps"] = n
        state["next_steps"] = now + STEPS_EVERY_S
        state["health_due"] = True  # sent by the main thread (tank_health reads the world's counters)

    def on_record(rec) -> None:
        t = rec.t_s
        ended = rec.stage == Stage.ENDED
        if t >= state["next_trace_t"] or ended:
            state["next_trace_t"] = t + TRACE_INTERVAL_S - 1e-9
            send(TracePoint.from_step(rec))
        now = time.perf_counter()
        if now >= state["next_publish"] or ended:
            state["next_publish"] = now + min_publish_s
            send(Telemetry.from_step(rec, trial_id, mode))
        if now >= state["next_steps"]:
            flush_steps(now)

    def send_next_prompt() -> None:
        """The next timed prompt, when it changed (prompts, acknowledgements and stages change it)."""
        nxt = run.next_prompt()
        msg = NextPrompt(None, None) if nxt is None else NextPrompt(nxt[0], nxt[1])
        if msg != state.get("next_prompt"):
            state["next_prompt"] = msg
            send(msg)

    def on_event(ev) -> None:
        send(EventMessage.from_log(ev))
        if ev.type == "prompt":
            send(Prompt(ev.prompt_kind, round(float(ev.t_s), 4)))
        if ev.type in ("prompt", "ack", "stage"):
            send_next_prompt()

    def on_finish(summary, status) -> None:
        flush_steps(time.perf_counter())
        detail = run.end_detail if runner.error is None else runner.error_line
        send(Finish(EndReason(status), detail, None if summary is None else json_safe(summary), runner.error))

    runner = PacedRunner(run, speed=job.speed, on_record=on_record, on_event=on_event, on_finish=on_finish,
                         name=f"tankside-trial-{trial_id}")
    send(Started(camera=gives_pictures(run.world, job.camera_fps)))
    send_next_prompt()
    runner.start()
    world = run.world
    camera_period = 1.0 / job.camera_fps if job.camera_fps > 0 else None
    next_camera = time.perf_counter()
    while runner.is_alive():
        try:
            now = time.perf_counter()
            if camera_period is not None and now >= next_camera:  # the camera view, off the step's thread
                next_camera = now + camera_period
                try:
                    frame = camera_frame(world, run.t_s)
                except Exception:  # noqa: BLE001 - a picture that cannot be encoded is skipped
                    frame = None
                if frame is not None:
                    send(frame)
            if state.get("health_due"):
                state["health_due"] = False
                try:
                    send(tank_health(world, run.writer, run.video))
                except Exception:  # noqa: BLE001 - counters read while the step changes them
                    pass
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
            case EmergencyStop(reason):
                hold = getattr(world, "hold_now", None)
                if callable(hold):  # a real tank's link: "stop and hold" now, not at the next step
                    hold()
                run.emergency_stop(reason)
                runner.request_stop(reason)  # wakes the runner; the trial ends as stopped
            case Acknowledge(kind):
                try:
                    runner.acknowledge(kind)
                except ValueError:
                    pass
    runner.join()
    conn.close()
