"""The simulated top camera: renders the simulated tank as a grey camera frame.

What a frame shows: the floor with uneven lighting (vignette and a left-right gradient), the walls around
the 100 x 100 cm area, the start box (its hypotenuse wall with the door, a lid tinting the floor under it)
while it is in the tank, and every fish and the replica as a dark, elongated, tapering body of its real
length, slightly blurred and with sensor noise. The image is y-down; the mapping from the world (cm, y up)
is a plain scale and offset (:meth:`CameraRenderer.world_to_px`); :meth:`CameraRenderer.tank_corners_px`
gives the four tank corners an operator would click for the calibration.

Speed: the static background (floor, walls, box) is rendered once per box state and cached together with a
bank of precomputed noise frames; a frame is a copy of one cached noisy background (chosen per frame by the
seeded generator) with each body drawn into a small patch (cv2.fillPoly, anti-aliased, sub-pixel), blurred
and given the same noise. Deterministic given the seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from controller.config import TankConfig
from controller.sim.config import CameraConfig
from controller.geometry import Tank

_SHIFT = 4  # fixed-point bits for sub-pixel drawing
_ONE = 1 << _SHIFT

FISH = "fish"
ROBOT = "robot"


@dataclass(slots=True)
class DrawnBody:
    """One body to draw: pose in the world frame (cm, y up, rad) and its length; kind 'fish' or 'robot'."""

    x_cm: float
    y_cm: float
    heading_rad: float
    body_length_cm: float
    kind: str = FISH


@dataclass(frozen=True, slots=True)
class DrawnBox:
    present: bool = True
    lid: bool = True
    door_open: bool = False


def body_outline(length: float, width_ratio: float, n: int = 12) -> np.ndarray:
    """A guppy-like outline in body coordinates (head towards +x), its area centroid at the origin.

    Width profile along the body, s in [0, 1] from the tail tip to the snout: a blunt head, the widest
    point at 70 % of the length and a tapering tail. Returned as (2n, 2) float points.
    """
    s = np.linspace(0.0, 1.0, n)
    half_w = 0.5 * width_ratio * length * np.where(
        s < 0.7, 0.25 + 0.75 * np.sin(0.5 * np.pi * s / 0.7), np.sqrt(np.clip(1 - ((s - 0.7) / 0.3) ** 2, 0, 1))
    )
    half_w[-1] = 0.0
    x = (s - 0.5) * length
    upper = np.stack([x, half_w], 1)
    lower = np.stack([x[::-1], -half_w[::-1]], 1)
    poly = np.concatenate([upper, lower])
    # area centroid of the polygon (shoelace), so that the drawn body is centred on the pose
    xs, ys = poly[:, 0], poly[:, 1]
    xn, yn = np.roll(xs, -1), np.roll(ys, -1)
    cross = xs * yn - xn * ys
    area = cross.sum() / 2
    if abs(area) > 1e-12:
        cx = ((xs + xn) * cross).sum() / (6 * area)
        cy = ((ys + yn) * cross).sum() / (6 * area)
        poly = poly - [cx, cy]
    return poly


class CameraRenderer:
    """Renders frames of ``resolution_px`` x ``resolution_px``; see the module docstring."""

    def __init__(self, camera: CameraConfig, tank: TankConfig, *, resolution_px: int | None = None,
                 seed: int = 0) -> None:
        res = int(resolution_px if resolution_px is not None else camera.resolution_px)
        if not 64 <= res <= 2040:
            raise ValueError(f"camera resolution must be between 64 and 2040 px, got {res}")
        self.cfg = camera
        self.tank = Tank.from_config(tank)
        self.resolution_px = res
        self.width_px = self.height_px = res
        span_cm = max(tank.width_cm, tank.height_cm) + 2 * camera.margin_cm
        self.px_per_cm = res / span_cm
        # pixel centres at integer coordinates: the image's left edge is at world x = -span/2
        self._x0 = -span_cm / 2
        self._y0 = span_cm / 2
        self._rng = np.random.default_rng(seed)
        self._noise = self._noise_bank()
        self._backgrounds: dict[DrawnBox, tuple[np.ndarray, list[np.ndarray]]] = {}
        self._outline = {}
        self._blur_px = camera.blur_sigma_cm * self.px_per_cm
        self.frame_index = 0

    # -- geometry ----------------------------------------------------------------------------------
    def world_to_px(self, x_cm: float, y_cm: float) -> tuple[float, float]:
        s = self.px_per_cm
        return ((x_cm - self._x0) * s - 0.5, (self._y0 - y_cm) * s - 0.5)

    def px_to_world(self, u: float, v: float) -> tuple[float, float]:
        s = self.px_per_cm
        return ((u + 0.5) / s + self._x0, self._y0 - (v + 0.5) / s)

    def tank_corners_px(self) -> list[tuple[float, float]]:
        """The tank's corners in pixels, clockwise from the top-left (as ``--tank-corners`` takes them)."""
        hw, hh = self.tank.half_width_cm, self.tank.half_height_cm
        return [self.world_to_px(-hw, hh), self.world_to_px(hw, hh), self.world_to_px(hw, -hh),
                self.world_to_px(-hw, -hh)]

    # -- static parts ------------------------------------------------------------------------------
    def _noise_bank(self) -> list[np.ndarray]:
        sigma = self.cfg.noise_sigma
        n = self.cfg.noise_bank_size
        shape = (self.height_px, self.width_px)
        if sigma <= 0:
            return [np.zeros(shape, np.int16)]
        return [np.rint(self._rng.normal(0.0, sigma, shape)).astype(np.int16) for _ in range(n)]

    def _pts(self, pts_cm) -> np.ndarray:
        return np.array([[round(c * _ONE) for c in self.world_to_px(x, y)] for x, y in pts_cm], np.int32)

    def clean_background(self, box: DrawnBox) -> np.ndarray:
        """The static scene without noise or animals, float32 grey levels."""
        cfg = self.cfg
        h, w = self.height_px, self.width_px
        yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
        r2 = ((xx - w / 2) ** 2 + (yy - h / 2) ** 2) / (0.5 * w * w)  # 1.0 at the corners
        light = (1.0 - cfg.lighting_falloff * r2) * (1.0 + cfg.lighting_gradient * (xx / w - 0.5))
        img = np.full((h, w), cfg.floor_level, np.float32)
        hw, hh = self.tank.half_width_cm, self.tank.half_height_cm
        tank_mask = np.zeros((h, w), np.uint8)
        cv2.fillPoly(tank_mask, [self._pts([(-hw, hh), (hw, hh), (hw, -hh), (-hw, -hh)])], 255,
                     cv2.LINE_AA, _SHIFT)
        a = tank_mask.astype(np.float32) / 255
        img = img * a + cfg.wall_level * (1 - a)
        if box.present:
            tri = self.tank.box_triangle()
            if box.lid:
                lid = np.zeros((h, w), np.uint8)
                cv2.fillPoly(lid, [self._pts(tri)], 255, cv2.LINE_AA, _SHIFT)
                img *= 1.0 - cfg.lid_darkening * lid.astype(np.float32) / 255
            # the hypotenuse wall, with the door in its middle (drawn lighter when open: a gap)
            p1, p2 = tri[1], tri[2]
            thick = max(1, round(cfg.box_wall_cm * self.px_per_cm))
            wall = np.zeros((h, w), np.uint8)
            dx, dy = self.tank.door
            L = math.hypot(p2[0] - p1[0], p2[1] - p1[1])
            ux, uy = (p2[0] - p1[0]) / L, (p2[1] - p1[1]) / L
            half_door = self.tank.door_width_cm / 2
            segs = [(p1, (dx - ux * half_door, dy - uy * half_door)), ((dx + ux * half_door, dy + uy * half_door), p2)]
            if not box.door_open:
                segs.append(((dx - ux * half_door, dy - uy * half_door), (dx + ux * half_door, dy + uy * half_door)))
            for a_, b_ in segs:
                pa, pb = self._pts([a_, b_])
                cv2.line(wall, tuple(int(v) for v in pa), tuple(int(v) for v in pb), 255, thick, cv2.LINE_AA, _SHIFT)
            wa = wall.astype(np.float32) / 255
            img = img * (1 - wa) + cfg.box_wall_level * wa
        img *= light
        if self._blur_px > 0.3:
            img = cv2.GaussianBlur(img, (0, 0), self._blur_px)
        return img

    def _background(self, box: DrawnBox) -> tuple[np.ndarray, list[np.ndarray]]:
        got = self._backgrounds.get(box)
        if got is None:
            clean = self.clean_background(box)
            noisy = [np.clip(clean + n, 0, 255).astype(np.uint8) for n in self._noise]
            got = (clean, noisy)
            self._backgrounds[box] = got
        return got

    # -- frames ------------------------------------------------------------------------------------
    def _outline_px(self, length_cm: float) -> np.ndarray:
        key = round(length_cm, 4)
        o = self._outline.get(key)
        if o is None:
            o = body_outline(length_cm, self.cfg.body_width_ratio) * self.px_per_cm
            self._outline[key] = o
        return o

    def render(self, entities: list[DrawnBody], box: DrawnBox = DrawnBox(), *, noise_index: int | None = None,
               out: np.ndarray | None = None) -> np.ndarray:
        """One uint8 grey frame with the given bodies (world poses) and box state. ``out``: the array to draw
        it into (a slot of the video recorder's ring, controller/video/recorder.py), returned; else a new one.
        The frame is the same either way."""
        clean, noisy = self._background(box)
        k = int(self._rng.integers(len(noisy))) if noise_index is None else noise_index % len(noisy)
        if out is None:
            frame = noisy[k].copy()
        else:
            if out.shape != noisy[k].shape or out.dtype != np.uint8:
                raise ValueError(f"the frame buffer is {out.shape} {out.dtype}, the camera renders "
                                 f"{noisy[k].shape} uint8")
            np.copyto(out, noisy[k])
            frame = out
        noise = self._noise[k]
        self.frame_index += 1
        if not entities:
            return frame
        h, w = frame.shape
        blur = self._blur_px
        pad = int(math.ceil(3 * blur)) + 2
        for e in entities:
            outline = self._outline_px(e.body_length_cm)
            c, s = math.cos(e.heading_rad), math.sin(e.heading_rad)
            u0, v0 = self.world_to_px(e.x_cm, e.y_cm)
            # body (bx, by) -> image: u = u0 + bx c - by s ; v = v0 - (bx s + by c)   (image is y-down)
            us = u0 + outline[:, 0] * c - outline[:, 1] * s
            vs = v0 - (outline[:, 0] * s + outline[:, 1] * c)
            x1, x2 = max(0, int(us.min()) - pad), min(w, int(us.max()) + pad + 2)
            y1, y2 = max(0, int(vs.min()) - pad), min(h, int(vs.max()) + pad + 2)
            if x1 >= x2 or y1 >= y2:
                continue
            mask = np.zeros((y2 - y1, x2 - x1), np.uint8)
            pts = np.stack([np.rint((us - x1) * _ONE), np.rint((vs - y1) * _ONE)], 1).astype(np.int32)
            cv2.fillPoly(mask, [pts], 255, cv2.LINE_AA, _SHIFT)
            a = mask.astype(np.float32) * (1.0 / 255)
            if blur > 0.3:
                a = cv2.GaussianBlur(a, (0, 0), blur)
            level = self.cfg.robot_level if e.kind == ROBOT else self.cfg.fish_level
            # the body shades the lit floor: darker levels are reached through the same lighting
            patch_clean = clean[y1:y2, x1:x2]
            body = level * patch_clean / max(self.cfg.floor_level, 1.0)
            under = frame[y1:y2, x1:x2].astype(np.float32) - noise[y1:y2, x1:x2]
            patch = under * (1 - a) + body * a + noise[y1:y2, x1:x2]
            frame[y1:y2, x1:x2] = np.clip(patch, 0, 255).astype(np.uint8)
        return frame


def entities_from_observation(obs, world, robot_body_length_cm: float | None = None) -> tuple[list[DrawnBody], DrawnBox]:
    lengths = list(getattr(world, "fish_body_lengths_cm", []) or [])
    ents: list[DrawnBody] = []
    truth_fish = obs.truth_fish if obs.truth_fish is not None else obs.fish
    for i, p in enumerate(truth_fish):
        if p is None:
            continue
        L = lengths[i] if i < len(lengths) else 3.0
        ents.append(DrawnBody(p.x_cm, p.y_cm, p.heading_rad, L, FISH))
    r = obs.truth_robot if obs.truth_robot is not None else obs.robot
    if r is not None:
        if robot_body_length_cm is None:
            robot_body_length_cm = world.cfg.robot.body_length_cm
        ents.append(DrawnBody(r.x_cm, r.y_cm, r.heading_rad, robot_body_length_cm, ROBOT))
    box = DrawnBox(bool(getattr(world, "box_present", False)), bool(getattr(world, "lid_present", False)),
                   bool(getattr(world, "door_open", False)))
    return ents, box
