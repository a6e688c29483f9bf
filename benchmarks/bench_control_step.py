"""One whole control step (track, behave, command, record, publish) at 2040 x 2040 px, on one core.

Issue 3's target: the controller's step under 5 ms at the 99th percentile at 2040 x 2040.

The trial: controller.loop.simulated_trial(..., camera=True, resolution=2040), a TrialRun over a
TrackedWorld (the simulated tank rendered by the camera model, then tracked). Per step it measures

- **step**: ``run.step()`` as a whole: observe (render + track), timeline, behave, command, record;
- **render**: the simulated camera's rendering inside observe. On a real tank the camera does this, so it
  is the simulation's cost, not the controller's;
- **controller step** = step - render: what the control loop itself costs per frame (track, behave,
  command, record);
- **track**: the tracker's update alone (controller.tracking.tracker.Tracker.update);
- **publish**: what the service does with the step's record: the telemetry message built by
  controller.messages.Telemetry.from_record, pickled as the worker's pipe sends it, and its to_json()
  JSON-encoded once as the service's hub does (server.live.encode);
- **baseline**: bare OpenCV on the same frame (absdiff against the background, threshold, findContours
  on the full frame), the least any tracker must do; ratio = controller step / baseline.

The track file is flushed every 25 steps (its real-time cadence: once a second of wall time), inside the
timed step. The protocol is shortened (``--acclimatisation``, ``--trial``) so that the run takes a minute; the steps
cover milling, emergence and the trial. The timers wrap the renderer's and the tracker's methods on this
one world instance (nothing in the controller is changed).

With and without recording (issue 25): the same trial is run without a video and with the camera's
frames recorded (controller/video: h264 in the encoder's own process, pinned to another core than the
step's, as the worker's process has the machine's other cores; the renderer draws each frame straight
into the recorder's shared-memory ring), both paced at the camera's rate (one step every dt_s of wall
time, so that the encoder sees the frames as fast as a tank makes them). ``--repeat`` runs of each,
alternating (without, with, without, with ...) so that both see the same load from other jobs; at the
end the medians of the runs' p50 and p99 with and without recording, their difference and ratio, the
runs' own spread of the p99 (the noise the difference is compared with), the encoder's CPU time per
frame, the frames dropped, the frames drawn into the ring and the file's size (and per 10 minutes).
Rendering now writes into the ring instead of a new array, so the "whole step" p99 (render included)
is printed too. ``--no-video``: only the runs without.

Run: .venv/bin/python benchmarks/bench_control_step.py [--resolution 2040] [--trial 40] [--cpu 0] [--repeat 3]
     [--no-video] [--thread-too] [--unpaced] [--profile out.prof]   (cProfile of the controller's part)
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from controller.config import load_config
from controller.loop import simulated_trial
from controller.messages import Telemetry
from server.live import encode


ALLOWED_CPUS = sorted(os.sched_getaffinity(0))  # before the runs pin this thread to one of them


def pct(a, q: float) -> float:
    return float(np.percentile(np.asarray(a) * 1e3, q))


def row(name: str, a) -> str:
    a = np.asarray(a)
    return (f"  {name:<34} p50 {pct(a, 50):7.3f} ms   p99 {pct(a, 99):7.3f} ms   max {a.max() * 1e3:7.2f} ms"
            f"   mean {a.mean() * 1e3:6.3f} ms")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=2040)
    ap.add_argument("--acclimatisation", type=float, default=4.0, help="s (protocol.acclimatisation_s)")
    ap.add_argument("--trial", type=float, default=40.0, help="s (protocol.trial_duration_s)")
    ap.add_argument("--mode", default="competent")
    ap.add_argument("--seed", type=int, default=3)
    ap.add_argument("--cpu", type=int, default=None, help="the core to run on (default: the first allowed)")
    ap.add_argument("--profile", metavar="FILE", help="cProfile the steps into FILE and print the top entries")
    ap.add_argument("--dump", metavar="FILE", help="save the per-step times (s) and stages as .npz")
    ap.add_argument("--no-video", action="store_true", help="only the run without recording")
    ap.add_argument("--thread-too", action="store_true", help="also a run with the encoder in a thread of this process")
    ap.add_argument("--unpaced", action="store_true", help="step as fast as possible (the encoder then drops most frames)")
    ap.add_argument("--encoder-nice", type=int, default=None,
                    help="set the encoder process's niceness (default: its own, controller/video/encoder_process.py)")
    ap.add_argument("--copy-too", action="store_true",
                    help="also runs as before the ring: the renderer makes its own array, the step copies it in")
    ap.add_argument("--nice0-too", action="store_true", help="also runs with the encoder process at nice 0")
    ap.add_argument("--repeat", type=int, default=3,
                    help="runs of each (without, with, without, with ...: alternating, so both see the same load)")
    args = ap.parse_args()
    names = ["without recording"] + ([] if args.no_video else ["with recording"])
    if args.thread_too and not args.no_video:
        names.append("with recording (thread)")
    if args.nice0_too and not args.no_video:
        names.append("with recording (nice 0)")
    if args.copy_too and not args.no_video:
        names.append("with recording (copy)")
    runs: dict[str, list[dict]] = {n: [] for n in names}
    for i in range(max(1, args.repeat)):
        for name in names:
            print(f"\n-- run {i + 1} of {args.repeat}: {name}")
            runs[name].append(measure(args, record=name != "without recording",
                                      encoder_in="thread" if "thread" in name else "process",
                                      encoder_nice=0 if "nice 0" in name else args.encoder_nice,
                                      copy="copy" in name))
    report(runs)


def median_of(runs: list[dict], key: str) -> float:
    return float(np.median([r[key] for r in runs]))


def runs_of(runs: list[dict], key: str) -> str:
    return " ".join(f"{r[key]:.2f}" for r in runs)


def report(runs: dict[str, list[dict]]) -> None:
    """The medians of the runs, with and without recording, their difference and the runs' own spread."""
    print("\nthe step (controller step + publish; whole step = + the simulated camera's rendering), "
          "medians of the runs:")
    for name, rs in runs.items():
        p99s = runs_of(rs, "p99")
        print(f"  {name:<24} p50 {median_of(rs, 'p50'):6.3f} ms   p99 {median_of(rs, 'p99'):6.3f} ms "
              f"(runs: {p99s})   whole step p99 {median_of(rs, 'whole_p99'):6.3f} ms   "
              f"({'met' if median_of(rs, 'p99') < 5.0 else 'NOT met'}: p99 < 5 ms)")
    r0 = runs["without recording"]
    p99_0, p50_0 = median_of(r0, "p99"), median_of(r0, "p50")
    spread = max(r["p99"] for r in r0) - min(r["p99"] for r in r0)
    for name, rs in runs.items():
        if name == "without recording":
            continue
        p99, p50 = median_of(rs, "p99"), median_of(rs, "p50")
        own = max(r["p99"] for r in rs) - min(r["p99"] for r in rs)
        noise = max(spread, own)
        c99, c99_0 = median_of(rs, "cpu_p99"), median_of(r0, "cpu_p99")
        c50, c50_0 = median_of(rs, "cpu_p50"), median_of(r0, "cpu_p50")
        print(f"  {name}, in the step thread's CPU time: p50 {c50:.3f} - {c50_0:.3f} = {c50 - c50_0:+.3f} ms, "
              f"p99 {c99:.3f} - {c99_0:.3f} = {c99 - c99_0:+.3f} ms (ratio {c99 / c99_0:.2f}); runs' p99: without "
              f"{runs_of(r0, 'cpu_p99')}, with {runs_of(rs, 'cpu_p99')}")
        print(f"  {name}: p99 {p99:.3f} - {p99_0:.3f} = {p99 - p99_0:+.3f} ms (ratio {p99 / p99_0:.2f}), "
              f"p50 {p50 - p50_0:+.3f} ms (ratio {p50 / p50_0:.2f}); the runs' own p99 spread "
              f"{noise:.3f} ms: {'within (or below)' if p99 - p99_0 <= noise else 'NOT within'} the noise")
        for r in rs:
            v = r["video"]
            print(f"    {v['frames']} frames encoded, {v['dropped']} dropped, encoder {v['enc_ms']:.1f} ms CPU per "
                  f"frame (core {v['core']}, nice {v['nice']}); {v['bytes'] / 1e6:.2f} MB = {v['bytes'] / max(v['frames'], 1) / 1e3:.1f}"
                  f" kB per frame -> {v['mb_per_10min']:.0f} MB per 10 minutes; frames written into the ring "
                  f"{v['in_place']} of {v['frames'] + v['dropped']}")


def measure(args, record: bool, encoder_in: str = "process", encoder_nice: int | None = None,
            copy: bool = False) -> dict:

    allowed = ALLOWED_CPUS
    cpu = args.cpu if args.cpu is not None else allowed[0]
    os.sched_setaffinity(0, {cpu})
    cv2.setNumThreads(1)
    cfg = load_config(None, {"protocol": {"acclimatisation_s": args.acclimatisation, "trial_duration_s": args.trial,
                                          "lid_prompt_after_s": 2.0, "box_prompt_after_s": 2.0,
                                          "experimenter_reaction_s": 0.5},
                             "camera": {"resolution_px": args.resolution}})
    tmp = tempfile.TemporaryDirectory()
    run = simulated_trial(cfg, args.mode, args.seed, Path(tmp.name) / "bench.hdf5", camera=True,
                          resolution=args.resolution)
    world = run.world
    recorder, core, nice = None, None, None
    if record:
        from controller.video import VideoSettings
        from controller.video.attach import record_video

        import resource

        children_cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        recorder = record_video(run, VideoSettings(encoder_in=encoder_in))
        if copy:  # the renderer draws into a new array, offer copies it into a slot (the recorder before the ring)
            world.frame_buffers = None
        others = [c for c in allowed if c != cpu]
        core = others[0] if others else cpu
        os.sched_setaffinity(recorder._proc.pid if recorder._proc is not None else recorder._thread.native_id, {core})
        if encoder_nice is not None and recorder._proc is not None:
            os.setpriority(os.PRIO_PROCESS, recorder._proc.pid, encoder_nice)
        nice = os.getpriority(os.PRIO_PROCESS, recorder._proc.pid) if recorder._proc is not None else None
    renderer, tracker = world.renderer, world.tracker
    timing = {"render": 0.0, "track": 0.0, "render_cpu": 0.0}
    perf, thread_cpu = time.perf_counter, time.thread_time  # wall time, and this thread's CPU time (not preempted)

    render_fn, update_fn = renderer.render, tracker.update

    def timed_render(*a, **kw):
        t0, c0 = perf(), thread_cpu()
        out = render_fn(*a, **kw)
        timing["render"] += perf() - t0
        timing["render_cpu"] += thread_cpu() - c0
        return out

    def timed_update(*a, **kw):
        t0 = perf()
        out = update_fn(*a, **kw)
        timing["track"] += perf() - t0
        return out

    renderer.render, tracker.update = timed_render, timed_update
    in_place = [0]  # frames the renderer drew straight into the recorder's ring (no copy in the step)
    if recorder is not None:
        offer_fn = recorder.offer

        def counted_offer(frame, t_s):
            in_place[0] += frame is not None and frame is getattr(recorder, "_handed_out", None)
            return offer_fn(frame, t_s)

        recorder.offer = counted_offer
    # The track file is flushed every flush_interval_s of wall time (controller/tracks/writing.py): in real time
    # every 25 steps. Unpaced, this loop runs ~10x faster than real time and would flush 10x less often
    # per step, so the flush is done here by step count, inside the timed step, at the real-time cadence.
    writer = run.writer
    flush_every = max(1, round(writer.flush_interval_s / cfg.dt_s))
    writer.flush_interval_s = float("inf")
    bg = world.background.image
    thr = cfg.tracking.threshold

    step_s, render_s, track_s, publish_s, pickle_s, baseline_s, stages = [], [], [], [], [], [], []
    cpu_s = []  # the controller step + publish in this thread's CPU time: what the step costs, load aside
    profiler = None
    if args.profile:
        import cProfile

        profiler = cProfile.Profile()
    print(f"\n== {'with recording the video (encoder in a ' + encoder_in + ')' if record else 'without recording the video'} ==")
    print(f"control step at {args.resolution}x{args.resolution} px, one core (cpu {cpu}); "
          f"mode {args.mode}, trial {args.trial:g} s after {args.acclimatisation:g} s of acclimatisation")
    wall0 = perf()
    next_t = perf()
    while not run.done:
        if not args.unpaced:  # the camera's cadence: one frame every dt_s of wall time
            next_t += cfg.dt_s
            delay = next_t - perf()
            if delay > 0:
                time.sleep(delay)
        timing["render"] = timing["track"] = timing["render_cpu"] = 0.0
        if profiler is not None:
            profiler.enable()
        t0, c0 = perf(), thread_cpu()
        rec = run.step()
        if rec.step % flush_every == flush_every - 1:
            writer.flush()
        t1 = perf()
        if profiler is not None:
            profiler.disable()
        msg = Telemetry.from_step(rec, 1, args.mode)
        blob = pickle.dumps(msg)
        t2 = perf()
        encode(pickle.loads(blob).to_json())
        t3, c3 = perf(), thread_cpu()
        cpu_s.append(c3 - c0 - timing["render_cpu"])
        frame = world.last_frame
        d = cv2.absdiff(frame, bg)
        _, b = cv2.threshold(d, thr, 255, cv2.THRESH_BINARY)
        cv2.findContours(b, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        t4 = perf()
        step_s.append(t1 - t0)
        render_s.append(timing["render"])
        track_s.append(timing["track"])
        publish_s.append(t3 - t1)
        pickle_s.append(t2 - t1)
        baseline_s.append(t4 - t3)
        stages.append(rec.stage)
    wall = perf() - wall0
    summary = run.finish()
    step = np.asarray(step_s)
    render = np.asarray(render_s)
    controller = step - render
    publish = np.asarray(publish_s)
    print(f"{len(step)} steps in {wall:.1f} s; trial {summary and summary.get('duration_s')} s; "
          f"tracking accuracy: {json.dumps(world.accuracy())}")
    print(row("whole step (render + controller)", step))
    print(row("  render (simulated camera)", render))
    print(row("controller step (step - render)", controller))
    print(row("  of which tracking", track_s))
    print(row("  of which the rest (behave, record)", controller - np.asarray(track_s)))
    print(row("publish (message + pickle + JSON)", publish))
    print(row("controller step + publish", controller + publish))
    print(row("  the same in CPU time (thread_time)", cpu_s))
    print(row("baseline: absdiff+threshold+contours", baseline_s))
    c99, b99 = pct(controller + publish, 99), pct(baseline_s, 99)
    print(f"  controller step + publish p99 / baseline p99: {c99 / b99:.2f}   "
          f"(p50: {pct(controller + publish, 50) / pct(baseline_s, 50):.2f})")
    print(f"  target: controller step + publish p99 < 5 ms: {'met' if c99 < 5.0 else 'NOT met'} ({c99:.3f} ms)")
    if args.dump:
        np.savez(args.dump, step=step, render=render, track=np.asarray(track_s), publish=publish,
                 baseline=np.asarray(baseline_s), stage=np.asarray([int(x) for x in stages]))
    if profiler is not None:
        import pstats

        profiler.dump_stats(args.profile)
        pstats.Stats(profiler).sort_stats("cumulative").print_stats(25)
    out = {"p50": pct(controller + publish, 50), "p99": c99, "whole_p99": pct(step + publish, 99),
           "cpu_p50": pct(cpu_s, 50), "cpu_p99": pct(cpu_s, 99)}
    if recorder is not None:
        meta = recorder.meta
        size = recorder.path.stat().st_size
        frames = meta["frames"]
        if recorder.encode_s:
            enc_ms = float(np.mean(recorder.encode_s)) * 1e3  # wall time per frame in the thread
        else:  # the encoder process's CPU time
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            enc_ms = (r1.ru_utime + r1.ru_stime - children_cpu0.ru_utime - children_cpu0.ru_stime) / max(frames, 1) * 1e3
        out["video"] = {"nice": nice, "in_place": in_place[0], "frames": frames, "dropped": meta["dropped"], "bytes": size, "core": core, "enc_ms": enc_ms,
                        "mb_per_10min": size / max(frames, 1) * (600.0 / cfg.dt_s) / 1e6}
    tmp.cleanup()
    return out


if __name__ == "__main__":
    main()
