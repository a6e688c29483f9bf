"""Pixel <-> world calibration through a homography from the four tank corners (docs/method.md §1).

Images are y-down; the world frame is cm with the origin at the tank centre and y up. The operator gives
the tank's corners in pixels clockwise from the top-left of the image (``--tank-corners
"x,y;x,y;x,y;x,y"``); they map to (-W/2, +H/2), (+W/2, +H/2), (+W/2, -H/2), (-W/2, -H/2).
Pixel coordinates have pixel centres at integers (as cv2.moments returns them).

The per-frame conversions are plain Python floats (9 multiplications), no numpy on 2-vectors.
"""

from __future__ import annotations

import math

import numpy as np


class CalibrationError(ValueError):
    """Corners that cannot define the tank; the message says what to fix."""


def parse_corners(text: str) -> list[tuple[float, float]]:
    """``"x,y;x,y;x,y;x,y"`` -> four (x, y) pixel points; raises CalibrationError naming the problem."""
    parts = [p.strip() for p in str(text).strip().strip('"').split(";") if p.strip()]
    if len(parts) != 4:
        raise CalibrationError(
            f"--tank-corners needs exactly four points 'x,y;x,y;x,y;x,y' (clockwise from top-left), got {len(parts)}"
        )
    pts = []
    for p in parts:
        xy = p.split(",")
        if len(xy) != 2:
            raise CalibrationError(f"--tank-corners: point {p!r} is not 'x,y'")
        try:
            x, y = float(xy[0]), float(xy[1])
        except ValueError:
            raise CalibrationError(f"--tank-corners: point {p!r} is not two numbers") from None
        if not (math.isfinite(x) and math.isfinite(y)):
            raise CalibrationError(f"--tank-corners: point {p!r} is not finite")
        pts.append((x, y))
    return pts


def check_corners(pts: list[tuple[float, float]]) -> None:
    """Four points forming a convex quadrilateral, clockwise on screen from the top-left."""
    if len(pts) != 4:
        raise CalibrationError(f"the tank needs exactly four corners, got {len(pts)}")
    crosses = []
    for i in range(4):
        ax, ay = pts[i]
        bx, by = pts[(i + 1) % 4]
        cx, cy = pts[(i + 2) % 4]
        crosses.append((bx - ax) * (cy - by) - (by - ay) * (cx - bx))
    area = 0.5 * sum(pts[i][0] * pts[(i + 1) % 4][1] - pts[(i + 1) % 4][0] * pts[i][1] for i in range(4))
    if abs(area) < 1.0:
        raise CalibrationError("the four tank corners enclose no area (repeated or collinear points)")
    if all(c < 0 for c in crosses):
        raise CalibrationError("the tank corners go counter-clockwise; give them clockwise from the top-left")
    if not all(c > 0 for c in crosses):
        raise CalibrationError("the four tank corners do not form a convex quadrilateral (check their order)")
    # clockwise from the top-left: the first point must be the one nearest the image's top-left
    first = min(range(4), key=lambda i: pts[i][0] + pts[i][1])
    if first != 0:
        raise CalibrationError("the first tank corner must be the top-left one (clockwise from top-left)")


def homography(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The 3x3 projective map taking four src points to four dst points (float64, h33 = 1).

    Each pair gives two rows of the linear system A h = b in the eight unknowns h11..h32:
    u' = (h11 u + h12 v + h13) / (h31 u + h32 v + 1), v' likewise.
    """
    A = np.zeros((8, 8))
    b = np.zeros(8)
    for k, ((u, v), (x, y)) in enumerate(zip(src, dst)):
        A[2 * k] = [u, v, 1, 0, 0, 0, -u * x, -v * x]
        A[2 * k + 1] = [0, 0, 0, u, v, 1, -u * y, -v * y]
        b[2 * k], b[2 * k + 1] = x, y
    h = np.linalg.solve(A, b)
    return np.append(h, 1.0).reshape(3, 3)


class Calibration:
    """Homography between image pixels and the world frame (cm, y up)."""

    def __init__(self, corners_px: list[tuple[float, float]], width_cm: float = 100.0, height_cm: float = 100.0):
        pts = [(float(x), float(y)) for x, y in corners_px]
        check_corners(pts)
        self.corners_px = pts
        hw, hh = width_cm / 2, height_cm / 2
        world = np.array([(-hw, hh), (hw, hh), (hw, -hh), (-hw, -hh)], np.float64)
        H = homography(np.array(pts, np.float64), world)
        self.H = H / H[2, 2]
        self.Hinv = np.linalg.inv(self.H)
        self.Hinv /= self.Hinv[2, 2]
        self._h = [float(v) for v in self.H.ravel()]
        self._hi = [float(v) for v in self.Hinv.ravel()]
        # mean scale (px per cm) for converting lengths and areas
        side_px = sum(math.dist(pts[i], pts[(i + 1) % 4]) for i in range(4)) / 4
        self.px_per_cm = side_px / ((width_cm + height_cm) / 2)

    @classmethod
    def from_text(cls, text: str, width_cm: float = 100.0, height_cm: float = 100.0) -> "Calibration":
        return cls(parse_corners(text), width_cm, height_cm)

    def px_to_cm(self, u: float, v: float) -> tuple[float, float]:
        a, b, c, d, e, f, g, h, i = self._h
        w = g * u + h * v + i
        return ((a * u + b * v + c) / w, (d * u + e * v + f) / w)

    def cm_to_px(self, x: float, y: float) -> tuple[float, float]:
        a, b, c, d, e, f, g, h, i = self._hi
        w = g * x + h * y + i
        return ((a * x + b * y + c) / w, (d * x + e * y + f) / w)

    def direction_to_world(self, u: float, v: float, du: float, dv: float) -> float:
        """World angle (rad, y up) of the image direction (du, dv) at pixel (u, v)."""
        x0, y0 = self.px_to_cm(u, v)
        x1, y1 = self.px_to_cm(u + du, v + dv)
        return math.atan2(y1 - y0, x1 - x0)

    def direction_to_image(self, x: float, y: float, heading_rad: float) -> tuple[float, float]:
        """Unit image vector (du, dv) of a world heading at world point (x, y)."""
        u0, v0 = self.cm_to_px(x, y)
        u1, v1 = self.cm_to_px(x + 0.1 * math.cos(heading_rad), y + 0.1 * math.sin(heading_rad))
        n = math.hypot(u1 - u0, v1 - v0) or 1.0
        return ((u1 - u0) / n, (v1 - v0) / n)

    def as_text(self) -> str:
        return ";".join(f"{x:.2f},{y:.2f}" for x, y in self.corners_px)
