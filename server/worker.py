"""The trial worker: one process per trial, so that the control loop never shares a GIL with the service.

The service (server/tank.py) starts :func:`run_trial_worker` in a child process (multiprocessing
"forkserver": the controller's modules are imported once, each trial forks in milliseconds). In the
child, :class:`controller.pacing.PacedRunner` steps the trial in real time (or faster in simulation)
and its callbacks send small messages over a pipe; the child's main thread forwards the service's
commands (stop, abort, acknowledge) to the runner.

Messages to the service (tuples): ("started",), ("error", text), ("trace", point), ("tel", telemetry),
("event", t_s, type, text, pending_prompts), ("steps", [durations s]), ("finish", summary, status,
reason, error). Commands from the service: ("stop", reason), ("abort", reason), ("ack", kind).
If the service dies (the pipe closes) the worker aborts the trial, which closes the track file cleanly.
"""

from __future__ import annotations

import signal
import threading
import time
import traceback

from controller.record import PHASE_NAMES, STAGE_NAMES, Stage
from server.live import finite

TRACE_INTERVAL_S = 0.2  # the trace of a trial: at most 5 Hz of trial time
STEPS_EVERY_S = 0.5  # step durations are sent in batches, this often (wall time)


def _pose(p) -> dict | None:
    if p is None:
        return None
    return {"x_cm": round(p.x_cm, 3), "y_cm": round(p.y_cm, 3), "heading_rad": round(p.heading_rad, 4)}


def _xy(p) -> list | None:
    return None if p is None else [round(p.x_cm, 2), round(p.y_cm, 2)]


def telemetry_message(rec, trial_id: int, mode: str) -> dict:
    """The live telemetry message of one step record (sent to the service, JSON-encoded there once)."""
    target = rec.target_cm
    return {
        "type": "telemetry",
        "trial_id": trial_id,
        "step": rec.step,
        "t_s": round(rec.t_s, 4),
        "trial_time_s": finite(rec.trial_time_s),
        "stage": STAGE_NAMES[rec.stage],
        "phase": PHASE_NAMES[rec.phase],
        "mode": mode,
        "fish": [_pose(p) for p in rec.fish],
        "robot": _pose(rec.robot),
        "target_cm": None if target is None else [round(target[0], 3), round(target[1], 3)],
        "carefulness": finite(rec.carefulness),
        "avoidance_score": finite(rec.avoidance_score),
        "follow_score": finite(rec.follow_score),
        "quality": finite(rec.quality),
    }


def build_trial(job: dict):
    """The TrialRun of a job: the simulated tank, or the real one (``job["real"]``: camera, tank_corners,
    robot_udp, background; controller.hardware.real_trial). Prompts wait for acknowledgements when
    ``job["manual"]``."""
    from controller.config import config_from_dict
    from controller.experimenter import ManualExperimenter

    cfg = config_from_dict(job["cfg"])
    experimenter = ManualExperimenter() if job["manual"] else None
    real = job.get("real")
    if real:
        from controller.hardware import real_trial

        return real_trial(cfg, job["mode"], job["seed"], job["track_path"], camera=real["camera"],
                          tank_corners=real["tank_corners"], robot_udp=real["robot_udp"],
                          experimenter=experimenter or ManualExperimenter(), background=real["background"])
    from controller.loop import simulated_trial

    return simulated_trial(cfg, job["mode"], job["seed"], job["track_path"], experimenter=experimenter)


def run_trial_worker(conn, job: dict) -> None:
    """The child process's main function. ``job``: cfg (dict), mode, seed, track_path, manual, speed,
    min_publish_s, trial_id, attrs, real (None on a simulated tank)."""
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
        for k, v in job["attrs"].items():
            run.writer.set_attr(k, v)
    except ValueError as err:  # a bad set-up (controller.hardware.HardwareError ...): its one-line message
        send(("error", str(err).strip() or traceback.format_exc()))
        conn.close()
        return
    except Exception:
        send(("error", traceback.format_exc()))
        conn.close()
        return

    trial_id, mode = job["trial_id"], job["mode"]
    min_publish_s = job["min_publish_s"]
    state = {"next_trace_t": -1.0, "next_publish": 0.0, "next_steps": 0.0, "sent_steps": 0}
    runner: PacedRunner

    def flush_steps(now: float) -> None:
        d = runner.step_durations_s
        n = len(d)
        if n > state["sent_steps"]:
            send(("steps", d[state["sent_steps"]:n]))
            state["sent_steps"] = n
        state["next_steps"] = now + STEPS_EVERY_S

    def on_record(rec) -> None:
        t = rec.t_s
        ended = rec.stage == Stage.ENDED
        if t >= state["next_trace_t"] or ended:
            state["next_trace_t"] = t + TRACE_INTERVAL_S - 1e-9
            fish = rec.fish[0] if rec.fish else None
            send(("trace", (finite(t), finite(rec.trial_time_s), STAGE_NAMES[rec.stage], PHASE_NAMES[rec.phase],
                            finite(rec.carefulness), finite(rec.avoidance_score), finite(rec.follow_score),
                            _xy(fish), _xy(rec.robot))))
        now = time.perf_counter()
        if now >= state["next_publish"] or ended:
            state["next_publish"] = now + min_publish_s
            send(("tel", telemetry_message(rec, trial_id, mode)))
        if now >= state["next_steps"]:
            flush_steps(now)

    def on_event(ev) -> None:
        send(("event", float(ev.t_s), ev.type, ev.text, list(run.pending_prompts)))

    def on_finish(summary, status) -> None:
        flush_steps(time.perf_counter())
        reason = None
        for ev in reversed(run.events):
            if ev.type == "stage" and ev.text.startswith("ended"):
                reason = ev.text.split(":", 1)[-1].strip()
                break
        send(("finish", summary, status, reason, runner.error))

    runner = PacedRunner(run, speed=job["speed"], on_record=on_record, on_event=on_event, on_finish=on_finish,
                         name=f"tankside-trial-{trial_id}")
    send(("started",))
    runner.start()
    while runner.is_alive():
        try:
            if not conn.poll(0.05):
                continue
            cmd = conn.recv()
        except (EOFError, OSError):  # the service has gone: end the trial, keep the track readable
            runner.abort("the service stopped during the trial")
            break
        op = cmd[0]
        if op == "stop":
            runner.request_stop(cmd[1])
        elif op == "abort":
            runner.abort(cmd[1])
        elif op == "ack":
            try:
                runner.acknowledge(cmd[1])
            except ValueError:
                pass
    runner.join()
    conn.close()
