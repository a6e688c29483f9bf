"""A stand-in for the real tank on a laptop: a robot that speaks the UDP protocol and a top camera.

:class:`RobotEmulator` listens on UDP like the robot's bridge (controller.hardware.robot_udp), drives a
simulated differential-drive robot (controller.robot.simulated.SimulatedRobot, inside a simulated tank
with guppies, controller.sim.world.SimulatedWorld) with the targets it receives, reports the robot's
odometry back, and renders what a camera above the tank sees (controller.sim.camera). The controller side
is then exactly the real-tank path: camera frames -> calibration -> tracker -> behaviour -> UDP datagrams.

Two ways to run it:

- **lockstep** (tests): ``emulator.camera()`` is a FrameSource whose every ``read`` lets one control step
  pass in the emulated tank (apply the commands received so far, move, render); no thread, no wall clock.
- **real time** (rehearsals): ``emulator.start(speed)`` steps the tank in its own thread every dt / speed
  s of wall time; ``emulator.camera(lockstep=False)`` then delivers the newest frame like a live camera,
  and ``serve_mjpeg`` streams the frames over HTTP so that a separate controller process opens them with
  ``cv2.VideoCapture("http://host:port/stream.mjpg")`` exactly like an IP camera.

The experimenter's hands: :meth:`open_door`, :meth:`remove_lid`, :meth:`remove_box` (on the real tank the
person at the tank does these; the controller's world only prompts for them). :meth:`fail_camera` makes
the camera stop delivering frames (a cable pulled), for testing what the controller does then.

Run standalone: ``python -m controller.hardware.robot_emulator --listen 127.0.0.1:9000 --mjpeg
127.0.0.1:8081`` (see docs/hardware.md).
"""

from __future__ import annotations

import argparse
import collections
import queue
import socket
import sys
import threading
import time

import numpy as np

from controller.config import TanksideConfig
from controller.hardware.robot_udp import decode_command, encode_report, parse_address, resolve
from controller.hardware.settings import DEFAULT, HardwareSettings
from controller.sim.camera import CameraRenderer, entities_from_observation
from controller.tracking.sources import Frame, FrameIteration


class RobotEmulator:
    """The emulated tank behind a UDP robot endpoint and a camera; see the module docstring."""

    def __init__(self, cfg: TanksideConfig, *, listen: str = "127.0.0.1:0", n_fish: int = 1,
                 fish_in_box: bool = True, seed: int = 0, resolution_px: int | None = None,
                 settings: HardwareSettings = DEFAULT, report_odometry: bool = True) -> None:
        from controller.sim.world import SimulatedWorld

        self.cfg = cfg
        self.dt_s = cfg.dt_s
        seeds = np.random.SeedSequence(seed).spawn(2)
        self.world = SimulatedWorld(cfg, np.random.default_rng(seeds[0]), n_fish=n_fish, with_robot=True,
                                    fish_in_box=fish_in_box)
        self.renderer = CameraRenderer(cfg.camera, cfg.tank, resolution_px=resolution_px,
                                       seed=int(seeds[1].generate_state(1)[0]))
        host, port = parse_address(listen, option="listen", any_port=True)
        family, addr = resolve(host, port, option="listen")
        self.sock = socket.socket(family, socket.SOCK_DGRAM)
        self.sock.setblocking(False)
        self.sock.bind(addr)
        self.address = self.sock.getsockname()[:2]
        self.address_text = f"{self.address[0]}:{self.address[1]}"
        self._watchdog_steps = max(1, int(round(settings.robot_watchdog_s / self.dt_s)))
        self._max_bytes = settings.max_datagram_bytes
        self.report_odometry = report_odometry
        self._last_seq: dict[tuple, int] = {}
        self._reply_to: tuple | None = None
        self._last_cmd_step: int | None = None
        self._applied_seq: int | None = None
        self._report_seq = 0
        self._lock = threading.RLock()
        self.step_index = 0
        self.frame_index = 0
        self._started = False
        self.camera_failed: str | None = None
        self.commands: collections.deque = collections.deque(maxlen=100_000)  # (t_s, seq, target, cap)
        self.stale_datagrams = 0
        self.bad_datagrams = 0
        self.watchdog_stops = 0
        self._holding_by_watchdog = False
        self._frames: queue.Queue = queue.Queue(maxsize=1)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self._new_frame = threading.Condition()
        self.latest: Frame | None = None
        self._mjpeg = None

    # -- the operator's view ------------------------------------------------------------------------
    def tank_corners_px(self) -> list[tuple[float, float]]:
        return self.renderer.tank_corners_px()

    def tank_corners_text(self) -> str:
        """The four corners as ``--tank-corners`` takes them (as an operator would click them)."""
        return ";".join(f"{x:.2f},{y:.2f}" for x, y in self.tank_corners_px())

    def empty_frame(self) -> np.ndarray:
        """A photograph of the empty tank in its present box state (for the tracker's background)."""
        with self._lock:
            _, box = entities_from_observation(self.world.observe(), self.world, self.cfg.robot.body_length_cm)
            return self.renderer.render([], box)

    # -- the experimenter's hands ------------------------------------------------------------------
    def open_door(self) -> None:
        with self._lock:
            self.world.set_door_open(True)

    def remove_lid(self) -> None:
        with self._lock:
            self.world.remove_lid()

    def remove_box(self) -> None:
        with self._lock:
            self.world.remove_box()

    def fail_camera(self, reason: str = "the camera stopped delivering frames (emulated failure)") -> None:
        self.camera_failed = reason

    def restore_camera(self) -> None:
        """The cable is back: frames flow again (a lockstep camera that has failed stays failed)."""
        self.camera_failed = None

    # -- one control step of the emulated tank ------------------------------------------------------
    def _receive(self) -> None:
        newest = None
        while True:
            try:
                data, addr = self.sock.recvfrom(self._max_bytes + 1)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                break
            cmd = decode_command(data) if len(data) <= self._max_bytes else None
            if cmd is None:
                self.bad_datagrams += 1
                continue
            key = addr[:2]
            if cmd["seq"] <= self._last_seq.get(key, 0):
                self.stale_datagrams += 1
                continue
            self._last_seq[key] = cmd["seq"]
            newest = (cmd, key)
            self.commands.append((self.world.t_s, cmd["seq"], cmd["target_cm"], cmd["speed_cap_cm_s"]))
        if newest is not None:
            cmd, key = newest
            self._reply_to = key
            self._last_cmd_step = self.step_index
            self._applied_seq = cmd["seq"]
            self._holding_by_watchdog = False
            self.world.command(cmd["target_cm"], cmd["speed_cap_cm_s"])
        elif self._last_cmd_step is not None and not self._holding_by_watchdog \
                and self.step_index - self._last_cmd_step >= self._watchdog_steps:
            self.world.command(None, 0.0)  # the robot's watchdog: no news, hold still
            self._holding_by_watchdog = True
            self.watchdog_stops += 1

    def _report(self) -> None:
        if not self.report_odometry or self._reply_to is None:
            return
        self._report_seq += 1
        try:
            self.sock.sendto(encode_report(self._report_seq, self.world.robot.pose(), self._applied_seq),
                             self._reply_to)
        except OSError:
            pass

    def step(self) -> Frame:
        """Let one control step pass (the first call only renders the start) and return the camera frame."""
        with self._lock:
            self._receive()
            if self._started:
                self.world.advance()
                self.step_index += 1
            self._started = True
            self._report()
            obs = self.world.observe()
            ents, box = entities_from_observation(obs, self.world, self.cfg.robot.body_length_cm)
            img = self.renderer.render(ents, box)
            f = Frame(float(obs.t_s), img, self.frame_index, time.monotonic())  # captured: rendered now
            self.frame_index += 1
        return f

    @property
    def robot(self):
        return self.world.robot

    # -- real time ------------------------------------------------------------------------------------
    def start(self, speed: float = 1.0) -> None:
        """Step the tank in a thread at ``speed`` times real time; frames go to the live camera and MJPEG."""
        if self._thread is not None:
            return
        period = self.dt_s / float(speed)

        def loop() -> None:
            t0 = time.perf_counter()
            k = 0
            while not self._stop.is_set():
                f = self.step()
                if self.camera_failed is None:
                    try:
                        self._frames.get_nowait()  # newest wins
                    except queue.Empty:
                        pass
                    self._frames.put(f)
                    with self._new_frame:
                        self.latest = f
                        self._new_frame.notify_all()
                k += 1
                delay = t0 + k * period - time.perf_counter()
                if delay > 0:
                    self._stop.wait(delay)
                elif delay < -1.0:
                    t0 = time.perf_counter() - k * period

        self._thread = threading.Thread(target=loop, name="robot-emulator", daemon=True)
        self._thread.start()

    def camera(self, *, lockstep: bool = True, timeout_s: float = 1.0) -> "EmulatorCamera":
        return EmulatorCamera(self, lockstep=lockstep, timeout_s=timeout_s)

    def wait_frame(self, after_index: int, timeout_s: float) -> Frame | None:
        """The newest frame with an index above ``after_index`` (real-time mode), or None on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._new_frame:
            while self.latest is None or self.latest.index <= after_index:
                left = deadline - time.monotonic()
                if left <= 0 or self._stop.is_set():
                    return None
                self._new_frame.wait(left)
            return self.latest

    def serve_mjpeg(self, listen: str = "127.0.0.1:0", jpeg_quality: int = 90) -> str:
        """Stream the camera as MJPEG over HTTP (real-time mode); returns the URL of the stream."""
        from controller.hardware.mjpeg import MjpegServer

        host, port = parse_address(listen, option="--mjpeg", any_port=True)
        self._mjpeg = MjpegServer(self, host, port, jpeg_quality)
        return self._mjpeg.url

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self._new_frame:
            self._new_frame.notify_all()
        if self._mjpeg is not None:
            self._mjpeg.close()
        self.sock.close()


class EmulatorCamera(FrameIteration):
    """controller.tracking.sources.FrameSource over a RobotEmulator (lockstep or real time)."""

    def __init__(self, emulator: RobotEmulator, *, lockstep: bool = True, timeout_s: float = 1.0) -> None:
        self.emulator = emulator
        self.lockstep = lockstep
        self.timeout_s = timeout_s
        self.status = "ok"
        self._last_index = -1

    def read(self, timeout_s: float | None = None) -> Frame | None:
        if self.status != "ok":
            return None
        em = self.emulator
        if self.lockstep:
            if em.camera_failed is not None:
                self.status = f"failed: {em.camera_failed}"
                return None
            return em.step()
        f = em.wait_frame(self._last_index, self.timeout_s if timeout_s is None else timeout_s)
        if f is None:
            self.status = ("failed: " + em.camera_failed) if em.camera_failed else \
                "failed: no frame from the camera within the timeout"
            return None
        self._last_index = f.index
        return f

    def close(self) -> None:
        if self.status == "ok":
            self.status = "ended"


# -- standalone -------------------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    from controller.config import load_config

    p = argparse.ArgumentParser(
        prog="python -m controller.hardware.robot_emulator",
        description="Emulate the robot (UDP) and the top camera (MJPEG over HTTP) of a real tank.",
    )
    p.add_argument("--listen", default="127.0.0.1:9000", metavar="HOST:PORT", help="UDP address of the robot")
    p.add_argument("--mjpeg", default="127.0.0.1:8081", metavar="HOST:PORT", help="HTTP address of the camera")
    p.add_argument("--fish", type=int, default=1, help="live fish in the emulated tank")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--resolution", type=int, default=None, help="camera frame size in px (default: config)")
    p.add_argument("--speed", type=float, default=1.0, help="times real time")
    p.add_argument("--config", default=None, help="TOML configuration")
    p.add_argument("--background-out", metavar="IMAGE", help="write a photograph of the empty tank here")
    args = p.parse_args(argv)
    try:
        cfg = load_config(args.config)
        em = RobotEmulator(cfg, listen=args.listen, n_fish=args.fish, seed=args.seed,
                           resolution_px=args.resolution)
        if args.background_out:
            import cv2

            if not cv2.imwrite(args.background_out, em.empty_frame()):
                raise ValueError(f"cannot write {args.background_out}")
        em.start(args.speed)
        url = em.serve_mjpeg(args.mjpeg)
    except (ValueError, OSError) as err:
        print(f"robot emulator: {err}", file=sys.stderr)
        return 2
    print(f"robot (UDP): {em.address_text}\ncamera (MJPEG): {url}\n--tank-corners \"{em.tank_corners_text()}\"\n"
          "type door / lid / box (the experimenter's hands), fail / restore (pull / plug the camera cable), quit",
          file=sys.stderr, flush=True)
    import signal

    signal.signal(signal.SIGTERM, lambda *_: em._stop.set())
    actions = {"door": em.open_door, "lid": em.remove_lid, "box": em.remove_box, "fail": em.fail_camera,
               "restore": em.restore_camera}

    def keys() -> None:
        for line in sys.stdin:
            word = line.strip().lower()
            if word in ("quit", "exit"):
                em._stop.set()
                return
            if word in actions:
                actions[word]()
                print(f"done: {word}", file=sys.stderr, flush=True)
            elif word:
                print(f"unknown: {word!r} (door, lid, box, fail, restore, quit)", file=sys.stderr, flush=True)
        # stdin closed (run in the background): keep going until SIGTERM / Ctrl-C

    threading.Thread(target=keys, name="keys", daemon=True).start()
    try:
        while not em._stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        em.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
