"""End-to-end latency on the robot emulator: frame captured to robot command sent (median and p99).

The controller side is the real-tank path (controller.hardware): the emulator's camera frame ->
RealTankWorld (calibration, background, tracker) -> the competent behaviour -> the UDP datagram to the
emulated robot. The latency of a step runs from the frame's capture (``Frame.captured_s``: the emulator's
render finished) to the moment the command was handed to the socket (RealTankWorld.latency()).

Two runs in the same process, same trial and seed:
- lockstep (the baseline): each camera read renders the frame inline, so the latency is the controller's
  own work (tracking, behaviour, send) with nothing between capture and processing;
- real time: the emulator steps and renders in its own thread at 25 Hz and the controller waits for each
  new frame as for a live camera (hand-over between threads, the emulator's work alongside).

Run: .venv/bin/python benchmarks/bench_latency.py [--seconds 15] [--resolution 1024]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from controller.config import load_config
from controller.hardware import RealTankWorld, UdpRobotLink, trial_on_world
from controller.hardware.robot_emulator import RobotEmulator
from controller.tracking.calibration import Calibration


def run(cfg, resolution: int, seconds: float, realtime: bool, seed: int = 3) -> np.ndarray:
    em = RobotEmulator(cfg, resolution_px=resolution, seed=seed)
    cal = Calibration.from_text(em.tank_corners_text(), cfg.tank.width_cm, cfg.tank.height_cm)
    link = UdpRobotLink(em.address_text, cfg)
    background = em.empty_frame()
    if realtime:
        em.start(1.0)
    world = RealTankWorld(cfg, em.camera(lockstep=not realtime), cal, link, background=background)
    hands = {"door_opened": em.open_door, "lid_removed": em.remove_lid, "box_removed": em.remove_box}
    trial = trial_on_world(cfg, "competent", seed, None, world)
    steps = int(round(seconds / cfg.dt_s))
    lat = []
    try:
        for _ in range(steps):
            if trial.done:
                break
            for kind in list(trial.pending_prompts):
                hands[kind]()
                trial.acknowledge(kind)
            world.latency_s = None
            trial.step()
            if world.latency_s is not None:  # this step sent a command
                lat.append(world.latency_s)
        trial.request_stop("benchmark done")
        while not trial.done:
            trial.step()
        trial.finish()
    finally:
        em.close()
    return np.asarray(lat)


def describe(name: str, lat: np.ndarray) -> tuple[float, float]:
    med, p99 = float(np.median(lat)) * 1e3, float(np.percentile(lat, 99)) * 1e3
    print(f"{name:<28} steps {lat.size:5d}   median {med:7.2f} ms   p99 {p99:7.2f} ms   max {lat.max() * 1e3:7.2f} ms")
    return med, p99


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seconds", type=float, default=15.0, help="trial time per run (s)")
    p.add_argument("--resolution", type=int, default=1024, help="camera frame size (px)")
    a = p.parse_args(argv)
    cfg = load_config(None, {"protocol": {"acclimatisation_s": 2.0, "lid_prompt_after_s": 1.0,
                                          "box_prompt_after_s": 1.0}})
    print(f"frame captured -> robot command sent, {a.resolution} px frames, competent trial, "
          f"{a.seconds:g} s per run, step period {cfg.dt_s * 1e3:.0f} ms")
    t0 = time.perf_counter()
    base = describe("lockstep (baseline)", run(cfg, a.resolution, a.seconds, realtime=False))
    t1 = time.perf_counter()
    real = describe("real time, 25 Hz camera", run(cfg, a.resolution, a.seconds, realtime=True))
    t2 = time.perf_counter()
    print(f"ratio real time / lockstep: median {real[0] / base[0]:.2f}x, p99 {real[1] / base[1]:.2f}x")
    print(f"p99 in real time is {real[1] / (cfg.dt_s * 1e3):.0%} of the {cfg.dt_s * 1e3:.0f} ms step "
          f"(wall: lockstep {t1 - t0:.1f} s, real time {t2 - t1:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
