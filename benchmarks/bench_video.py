"""The trial video (docs/video.md): codecs measured on the simulated camera's frames, and a re-tracking.

1. Encoders: the same rendered frames (a trial at --resolution, default 2040 px) encoded by each candidate
   (h264 at presets and qualities, vp9 realtime) on one thread: CPU time per frame, bytes per frame and
   MB per 10 minutes at 25 Hz. Baseline: the frame period (40 ms), which an encoder must stay under.
2. Recording and re-tracking: a trial recorded by controller.video (default settings), paced so that no
   frame is dropped, then re-tracked from its video (controller.video.retrack); the median distance of
   the fish between the re-tracked and the live track (cm), the frames, the file's size.

Run: .venv/bin/python benchmarks/bench_video.py [--resolution 2040] [--frames 250] [--trial 20]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import av

from controller.config import load_config
from controller.loop import simulated_trial
from controller.video import VideoSettings
from controller.video.attach import record_video
from controller.video.retrack import retrack

CANDIDATES = [
    ("h264 ultrafast crf 28 (default)", "libx264", "mp4", {"preset": "ultrafast", "crf": "28", "tune": "zerolatency"}),
    ("h264 ultrafast crf 34", "libx264", "mp4", {"preset": "ultrafast", "crf": "34", "tune": "zerolatency"}),
    ("h264 veryfast crf 30", "libx264", "mp4", {"preset": "veryfast", "crf": "30", "tune": "zerolatency"}),
    ("vp9 realtime cpu-used 8 crf 40", "libvpx-vp9", "webm", {"deadline": "realtime", "cpu-used": "8", "crf": "40", "b": "0"}),
]


def config(resolution: int, trial_s: float):
    return load_config(None, {"protocol": {"acclimatisation_s": 2.0, "trial_duration_s": trial_s, "lid_prompt_after_s": 1.0,
                                           "box_prompt_after_s": 1.0, "experimenter_reaction_s": 0.5},
                              "camera": {"resolution_px": resolution}})


def encoders(args, tmp: Path) -> None:
    cfg = config(args.resolution, 60.0)
    run = simulated_trial(cfg, "competent", 3, tmp / "frames.hdf5", camera=True, resolution=args.resolution)
    frames = []
    while not run.done and len(frames) < args.frames:
        run.step()
        frames.append(run.world.last_frame)
    run.finish()
    print(f"1. encoders, {len(frames)} rendered frames of {args.resolution} x {args.resolution} px, one thread; "
          f"baseline: the frame period {1e3 * cfg.dt_s:.0f} ms")
    for name, codec, ext, opts in CANDIDATES:
        path = tmp / f"enc.{ext}"
        out = av.open(str(path), "w")
        s = out.add_stream(codec, rate=25, options=opts)
        s.width = s.height = args.resolution
        s.pix_fmt, s.gop_size = "yuv420p", 25
        s.codec_context.thread_count = 1
        c0 = time.process_time()
        for f in frames:
            for p in s.encode(av.VideoFrame.from_numpy_buffer(f, format="gray")):
                out.mux(p)
        for p in s.encode():
            out.mux(p)
        out.close()
        cpu_ms = (time.process_time() - c0) / len(frames) * 1e3
        per_frame = path.stat().st_size / len(frames)
        print(f"  {name:<34} cpu {cpu_ms:6.1f} ms/frame ({cpu_ms / (1e3 * cfg.dt_s):4.2f} of the period)   "
              f"{per_frame / 1e3:6.1f} kB/frame   {per_frame * 15000 / 1e6:6.0f} MB per 10 minutes")


def record_and_retrack(args, tmp: Path) -> None:
    cfg = config(args.resolution, args.trial)
    track = tmp / "trial.hdf5"
    run = simulated_trial(cfg, "competent", 5, track, camera=True, resolution=args.resolution)
    rec = record_video(run, VideoSettings(queue_frames=250))
    t0 = time.perf_counter()
    while not run.done:
        run.step()
        while (len(rec._free) < 4) if rec._proc is not None else (rec._queue.qsize() > 4):
            rec._collect() if rec._proc is not None else None  # paced by the encoder: no frame dropped
            time.sleep(0.002)
    run.finish()
    meta = rec.meta
    size = rec.path.stat().st_size
    print(f"2. recorded {meta['frames']} frames ({meta['dropped']} dropped) in {time.perf_counter() - t0:.1f} s: "
          f"{size / 1e6:.2f} MB, {size / max(meta['frames'], 1) / 1e3:.1f} kB/frame -> "
          f"{size / max(meta['frames'], 1) * 15000 / 1e6:.0f} MB per 10 minutes")
    t0 = time.perf_counter()
    res = retrack(track, tmp / "again.hdf5")
    print(f"   re-tracked {res['frames']} frames in {time.perf_counter() - t0:.1f} s, {res['frames_lost']} lost; "
          f"fish vs the live track: median {res['fish_distance_median_cm']:.3f} cm (target < 0.5 cm)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=2040)
    ap.add_argument("--frames", type=int, default=250)
    ap.add_argument("--trial", type=float, default=20.0, help="s of trial to record and re-track")
    ap.add_argument("--skip-encoders", action="store_true")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        if not args.skip_encoders:
            encoders(args, Path(d))
        record_and_retrack(args, Path(d))
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
