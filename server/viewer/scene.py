"""The 3-D view of the tank (viser): floor, walls and start box, the replica and the fish moving live.

It runs inside the service process on its own port (viser's own web server and thread), which the service
binds to 127.0.0.1 only: browsers reach it through the service at /viewer/ (server/viewer/proxy.py, behind
the token), and the live page embeds that in an iframe; the panel works without it. Use::

    viewer = start_viewer("127.0.0.1", 8081, cfg)   # port 0: any free port
    hub.subscribers.append(viewer.update)          # called with every telemetry message
    viewer.url                                     # "http://127.0.0.1:8081"
    viewer.close()

``update`` never blocks its caller (the service's event loop at 25 Hz of trial time, up to hundreds of
messages per second at high simulation speed): it only appends the poses to short trails and stores the
latest message. A daemon thread sends the scene to the browsers at most ``rate_hz`` times per second.

Scene units are metres (viser's camera defaults suit them): world cm / 100, z up, the water surface at
z = 0 and the floor below it. Telemetry fields: docs/api.md ("Live stream"); poses are
{"x_cm", "y_cm", "heading_rad"} or None when tracking lost the animal.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque

import numpy as np

from controller.config import TanksideConfig
from controller.geometry import Tank

log = logging.getLogger("tankside.viewer")

CM = 0.01  # metres per centimetre
DEFAULT_RATE_HZ = 15.0
DEFAULT_TRAIL_S = 5.0
TELEMETRY_HZ = 25.0
SWIM_DEPTH_CM = 2.0
WALL_HEIGHT_CM = 10.0
WALL_THICKNESS_CM = 1.0
FLOOR_CM = 4.0  # water depth shown

FISH_RGB = (230, 126, 34)
ROBOT_RGB = (31, 111, 178)
TARGET_RGB = (22, 160, 133)
CORNER_RGB = (142, 68, 173)
BOX_RGB = (160, 120, 60)
ANIMAL_SCALE = 2.0  # fish and replica are drawn twice life size so that they stay visible from above


def fish_mesh(length_cm: float) -> tuple[np.ndarray, np.ndarray]:
    """A small fish-like solid (elongated octahedron with a tail fin), nose along +x, in metres."""
    half = length_cm * CM / 2
    w, hgt = half * 0.35, half * 0.3
    v = np.array(
        [
            (half, 0, 0), (-half * 0.6, 0, 0),  # nose, tail root
            (0, w, 0), (0, -w, 0), (0, 0, hgt), (0, 0, -hgt),  # sides, back, belly
            (-half, 0, hgt * 0.9), (-half, 0, -hgt * 0.9),  # tail fin tips
        ],
        dtype=np.float32,
    )
    f = np.array(
        [
            (0, 2, 4), (0, 4, 3), (0, 3, 5), (0, 5, 2),
            (1, 4, 2), (1, 3, 4), (1, 5, 3), (1, 2, 5),
            (1, 6, 7), (1, 7, 6),
        ],
        dtype=np.uint32,
    )
    return v, f


def heading_wxyz(heading_rad: float) -> tuple[float, float, float, float]:
    """Quaternion (w, x, y, z) of a rotation by ``heading_rad`` about +z (counter-clockwise from +x)."""
    return (math.cos(heading_rad / 2), 0.0, 0.0, math.sin(heading_rad / 2))


def trail_segments(points: list[tuple[float, float, float]], z_m: float, window_s: float) -> np.ndarray:
    """(N-1, 2, 3) line segments in metres joining consecutive (x_cm, y_cm, t_s) points of the last
    ``window_s`` seconds (of trial-record time, so a trail spans the same time at any simulation speed)."""
    if points:
        newest = points[-1][2]
        points = [p for p in points if newest - p[2] <= window_s]
    if len(points) < 2:
        return np.zeros((0, 2, 3), dtype=np.float32)
    p = np.asarray([(x, y) for x, y, _ in points], dtype=np.float32) * CM
    seg = np.empty((len(p) - 1, 2, 3), dtype=np.float32)
    seg[:, 0, :2] = p[:-1]
    seg[:, 1, :2] = p[1:]
    seg[:, :, 2] = z_m
    return seg


class Viewer:
    """A viser server showing the tank; fed by :meth:`update`, drawn by its own thread."""

    def __init__(self, server, cfg: TanksideConfig | None = None, *, rate_hz: float = DEFAULT_RATE_HZ,
                 trail_s: float = DEFAULT_TRAIL_S, host: str = "127.0.0.1") -> None:
        self.server = server
        self.cfg = cfg or TanksideConfig()
        self.tank = Tank.from_config(self.cfg.tank)
        self.period_s = 1.0 / rate_hz
        self.trail_s = trail_s
        n_trail = max(2, int(round(trail_s * TELEMETRY_HZ)))
        self._lock = threading.Lock()
        self._fish_trails: list[deque] = []
        self._robot_trail: deque = deque(maxlen=n_trail)
        self._n_trail = n_trail
        self._latest: dict | None = None
        self._version = 0
        self._drawn_version = 0
        self._trial_id = None
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.frames_sent = 0
        self.updates = 0
        shown_host = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
        self.url = f"http://{shown_host}:{server.get_port()}"
        self._build_scene()
        self._thread = threading.Thread(target=self._run, name="tankside-viewer", daemon=True)
        self._thread.start()

    # -- the caller's side (event loop): cheap, never waits for the scene ------------------------------
    def update(self, telemetry: dict) -> None:
        """Take one telemetry message; returns at once (appends to the trails, keeps the latest)."""
        if telemetry.get("type", "telemetry") != "telemetry":
            return
        fish = telemetry.get("fish") or []
        robot = telemetry.get("robot")
        with self._lock:
            if telemetry.get("trial_id") != self._trial_id:
                self._trial_id = telemetry.get("trial_id")
                self._fish_trails.clear()
                self._robot_trail.clear()
            while len(self._fish_trails) < len(fish):
                self._fish_trails.append(deque(maxlen=self._n_trail))
            t = telemetry.get("t_s") or 0.0
            for trail, f in zip(self._fish_trails, fish):
                if f is not None:
                    trail.append((f["x_cm"], f["y_cm"], t))
            if robot is not None:
                self._robot_trail.append((robot["x_cm"], robot["y_cm"], t))
            self._latest = telemetry
            self._version += 1
        self.updates += 1
        self._wake.set()

    # -- the scene ---------------------------------------------------------------------------------------
    def _build_scene(self) -> None:
        sc = self.server.scene
        t = self.tank
        w, h = 2 * t.half_width_cm, 2 * t.half_height_cm
        try:
            self.server.initial_camera.position = (0.0, -0.75 * h * CM, 0.8 * h * CM)
            self.server.initial_camera.look_at = (0.0, 0.0, 0.0)
        except Exception:  # older viser: keep its default camera
            pass
        sc.set_up_direction("+z")
        sc.add_box("/tank/floor", color=(214, 230, 240), dimensions=(w * CM, h * CM, 0.2 * CM),
                   position=(0.0, 0.0, -FLOOR_CM * CM))
        wh, wt = WALL_HEIGHT_CM * CM, WALL_THICKNESS_CM * CM
        zc = (wh / 2) - FLOOR_CM * CM
        walls = {
            "east": ((w / 2) * CM + wt / 2, 0.0, wt, h * CM + 2 * wt),
            "west": (-(w / 2) * CM - wt / 2, 0.0, wt, h * CM + 2 * wt),
            "north": (0.0, (h / 2) * CM + wt / 2, w * CM, wt),
            "south": (0.0, -(h / 2) * CM - wt / 2, w * CM, wt),
        }
        for name, (x, y, dx, dy) in walls.items():
            sc.add_box(f"/tank/wall_{name}", color=(60, 70, 80), dimensions=(dx, dy, wh), position=(x, y, zc),
                       opacity=0.6)
        # the start box: a triangular prism
        tri = t.box_triangle()
        bottom, top = -FLOOR_CM * CM, (WALL_HEIGHT_CM - FLOOR_CM) * CM * 0.8
        verts = np.array([(x * CM, y * CM, bottom) for x, y in tri] + [(x * CM, y * CM, top) for x, y in tri],
                         dtype=np.float32)
        faces = np.array([(0, 1, 2), (3, 5, 4), (0, 3, 4), (0, 4, 1), (1, 4, 5), (1, 5, 2), (2, 5, 3), (2, 3, 0)],
                         dtype=np.uint32)
        sc.add_mesh_simple("/tank/start_box", verts, faces, color=BOX_RGB, opacity=0.35, side="double")
        dx, dy = t.door
        sc.add_icosphere("/tank/door", radius=0.8 * CM, color=(192, 57, 43), position=(dx * CM, dy * CM, 0.0))
        for i, (x, y) in enumerate(t.corner_targets(self.cfg.lead.corner_inset_cm)):
            sc.add_icosphere(f"/tank/corner_{i}", radius=0.6 * CM, color=CORNER_RGB, opacity=0.5,
                             position=(x * CM, y * CM, -FLOOR_CM * CM + 0.5 * CM))
        z = -SWIM_DEPTH_CM * CM
        self._z = z
        rv, rf = fish_mesh(self.cfg.robot.body_length_cm * ANIMAL_SCALE)
        self._robot = sc.add_mesh_simple("/robot/replica", rv, rf, color=ROBOT_RGB, position=(0.0, 0.0, z),
                                         visible=False)
        self._fv, self._ff = fish_mesh(self.cfg.guppy.body_length_cm * ANIMAL_SCALE)
        self._fish: list = []
        self._fish_trail_nodes: list = []
        self._robot_trail_node = sc.add_line_segments("/robot/trail", np.zeros((0, 2, 3), np.float32), ROBOT_RGB,
                                                      thickness=0.4 * CM)
        self._target = sc.add_icosphere("/robot/target", radius=1.0 * CM, color=TARGET_RGB, position=(0.0, 0.0, z),
                                        visible=False)

    def _trail_node(self, name: str, segments: np.ndarray, rgb: tuple[int, int, int]):
        """The trail as a whole new node of the same name (replaces the old one). Assigning ``points``
        of another length to the existing node is not redrawn reliably by viser's client."""
        return self.server.scene.add_line_segments(name, segments, rgb, thickness=0.4 * CM)

    def _ensure_fish(self, n: int) -> None:
        sc = self.server.scene
        while len(self._fish) < n:
            i = len(self._fish)
            self._fish.append(sc.add_mesh_simple(f"/fish/{i}/body", self._fv, self._ff, color=FISH_RGB,
                                                 position=(0.0, 0.0, self._z), visible=False))
            self._fish_trail_nodes.append(sc.add_line_segments(f"/fish/{i}/trail", np.zeros((0, 2, 3), np.float32),
                                                               FISH_RGB, thickness=0.4 * CM))

    def _draw(self) -> None:
        with self._lock:
            tel = self._latest
            version = self._version
            fish_trails = [list(d) for d in self._fish_trails]
            robot_trail = list(self._robot_trail)
        if tel is None or version == self._drawn_version:
            return
        z = self._z
        fish = tel.get("fish") or []
        self._ensure_fish(len(fish))
        with self.server.atomic():
            for i, node in enumerate(self._fish):
                f = fish[i] if i < len(fish) else None
                if f is None:
                    node.visible = False
                else:
                    node.position = (f["x_cm"] * CM, f["y_cm"] * CM, z)
                    node.wxyz = heading_wxyz(f.get("heading_rad") or 0.0)
                    node.visible = True
                pts = fish_trails[i] if i < len(fish_trails) else []
                self._fish_trail_nodes[i] = self._trail_node(f"/fish/{i}/trail", trail_segments(pts, z, self.trail_s),
                                                             FISH_RGB)
            r = tel.get("robot")
            if r is None:
                self._robot.visible = False
            else:
                self._robot.position = (r["x_cm"] * CM, r["y_cm"] * CM, z)
                self._robot.wxyz = heading_wxyz(r.get("heading_rad") or 0.0)
                self._robot.visible = True
            self._robot_trail_node = self._trail_node("/robot/trail", trail_segments(robot_trail, z, self.trail_s),
                                                      ROBOT_RGB)
            target = tel.get("target_cm")
            if target is None:
                self._target.visible = False
            else:
                self._target.position = (target[0] * CM, target[1] * CM, z)
                self._target.visible = True
        self.frames_sent += 1
        self._drawn_version = version  # only now: whoever waits for this version sees the whole frame drawn

    def _run(self) -> None:
        next_t = time.monotonic()
        while not self._stop.is_set():
            self._wake.wait(1.0)
            self._wake.clear()
            if self._stop.is_set():
                break
            now = time.monotonic()
            if now < next_t:
                time.sleep(next_t - now)  # at most rate_hz frames per second
            try:
                self._draw()
            except Exception:  # never let a drawing problem kill the thread silently
                log.exception("the 3-D viewer could not draw a frame")
            next_t = time.monotonic() + self.period_s

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=2.0)
        try:
            self.server.stop()
        except Exception:  # pragma: no cover - viser's own teardown
            log.debug("viser stop failed", exc_info=True)


def start_viewer(host: str = "127.0.0.1", port: int = 8081, cfg: TanksideConfig | None = None, *,
                 rate_hz: float = DEFAULT_RATE_HZ, trail_s: float = DEFAULT_TRAIL_S) -> Viewer:
    """Start viser on ``host:port`` (port 0: any free port; a taken port: viser tries the next ones)."""
    import viser  # local: the service starts without loading viser when the viewer is disabled

    server = viser.ViserServer(host=host, port=port, label="Tankside: the tank in 3-D", verbose=False)
    # embedded in the live page: a small control panel docked to the right edge and minimised (one click
    # opens it; it would cover half of the embedded view), no logo or share button over the tank
    server.gui.configure_theme(control_width="small", show_logo=False, show_share_button=False)
    server.gui.main_panel.dock_right()
    server.gui.main_panel.minimize()
    return Viewer(server, cfg, rate_hz=rate_hz, trail_s=trail_s, host=host)
