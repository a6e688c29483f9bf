"""Tracking speed on one core, with the ratio to a bare OpenCV baseline measured in the same run.

Frames: a fish and the replica swimming (and touching) in the rendered tank, pre-rendered before timing.
Baseline: absdiff against the background, threshold, findContours on the full frame (the least any
tracker must do). Tracker, full frame: every frame searched in full (roi_mode off). Tracker, ROI mode:
the default (search around the predictions, full frame only when a target is lost).

Run: .venv/bin/python benchmarks/bench_tracking.py [--resolution 2040] [--frames 400]
"""

from __future__ import annotations

import argparse
import math
import time

import cv2
import numpy as np

from controller.config import TanksideConfig
from controller.sim.camera import DrawnBox, CameraRenderer, DrawnBody
from controller.tracking.background import BackgroundModel
from controller.tracking.calibration import Calibration
from controller.tracking.tracker import Tracker


def scene(n: int, dt: float) -> list[list[DrawnBody]]:
    """A fish circling and the replica on a crossing circle: they meet (and touch) twice per lap."""
    out = []
    for k in range(n):
        t = k * dt
        fa, ra = 0.5 * t, -0.5 * t + math.pi
        out.append([
            DrawnBody(20 * math.cos(fa), 20 * math.sin(fa), fa + math.pi / 2, 3.0, "fish"),
            DrawnBody(21 * math.cos(ra), 21 * math.sin(ra), ra - math.pi / 2, 3.5, "robot"),
        ])
    return out


def bench(make_fn, frames, repeats: int = 3) -> float:
    """Best of ``repeats`` passes over the frames (a fresh tracker per pass: the scene does not wrap)."""
    best = 0.0
    for _ in range(repeats):
        fn = make_fn()
        t0 = time.perf_counter()
        for i, f in enumerate(frames):
            fn(i, f)
        best = max(best, len(frames) / (time.perf_counter() - t0))
    return best


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--resolution", type=int, default=2040)
    ap.add_argument("--frames", type=int, default=250)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    cfg = TanksideConfig()
    dt = cfg.dt_s
    cam = CameraRenderer(cfg.camera, cfg.tank, resolution_px=args.resolution, seed=1)
    box = DrawnBox(False, False, False)
    cal = Calibration(cam.tank_corners_px())
    bg_img = BackgroundModel.from_frames([cam.render([], box) for _ in range(9)]).image
    frames = [cam.render(e, box) for e in scene(args.frames, dt)]
    print(f"{len(frames)} frames of {args.resolution}x{args.resolution} px pre-rendered; one core")

    thr = cfg.tracking.threshold

    def baseline(i, f):
        d = cv2.absdiff(f, bg_img)
        _, b = cv2.threshold(d, thr, 255, cv2.THRESH_BINARY)
        cv2.findContours(b, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)

    def make(roi: bool):
        tc = cfg.tracking.model_copy(update={"roi_mode": roi})
        bg = BackgroundModel(bg_img, rate=tc.background_rate, stripes=tc.background_stripes)
        tr = Tracker(tc, cal, bg, fish_lengths_cm=[3.0], robot_length_cm=3.5, dt_s=dt)
        state = {"k": 0}

        def step(i, f):
            state["k"] += 1
            tr.update(f, state["k"] * dt)

        return tr, step

    base = bench(lambda: baseline, frames)
    fps_full = bench(lambda: make(False)[1], frames)
    fps_roi = bench(lambda: make(True)[1], frames)
    tr_roi, roi = make(True)
    for i, f in enumerate(frames):
        roi(i, f)
    print(f"bare OpenCV baseline (absdiff, threshold, findContours): {base:8.0f} frames/s")
    print(f"tracker, full frame every frame:                        {fps_full:8.0f} frames/s"
          f"  ratio to baseline {fps_full / base:.2f}  (target >= 400 frames/s)")
    print(f"tracker, ROI mode:                                      {fps_roi:8.0f} frames/s"
          f"  ratio to baseline {fps_roi / base:.2f}  (target >= 3000 frames/s; "
          f"{tr_roi.full_frames} of {tr_roi.frames} frames searched in full)")

    # per-frame latency of the ROI tracker (what a control step pays), four passes with a fresh tracker;
    # each pass's first frame is the initial full-frame search, reported on its own
    lat, first = [], []
    for _ in range(4):
        _, step = make(True)
        for i, f in enumerate(frames):
            t0 = time.perf_counter()
            step(i, f)
            (first if i == 0 else lat).append(time.perf_counter() - t0)
    lat_ms = np.array(lat) * 1e3
    print(f"ROI tracker latency per frame: median {np.median(lat_ms):.3f} ms, p99 {np.percentile(lat_ms, 99):.3f} ms, "
          f"max {lat_ms.max():.3f} ms; first frame (full search) {1e3 * np.median(first):.3f} ms")


if __name__ == "__main__":
    main()
