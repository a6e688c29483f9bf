"""Detection: dark animals on the light floor, as blobs with a centroid and a body axis.

Pipeline (all in pixels; calibration converts later):

1. difference ``background - frame`` (animals are darker than the floor, so brightening changes such as
   a removed box wall are ignored), thresholded at ``threshold`` grey levels;
2. full frame: on the subsampled difference image (every ``factor``-th pixel), a morphological closing
   (3 x 3) and the external contours give candidate rectangles; ROI mode: rectangles around the
   predictions instead;
3. in each (merged) rectangle at full resolution: connected components filtered by area; per component
   the moments of the difference image within it (weighted by darkness, so anti-aliased edges count by
   their share): centroid m10/m00, m01/m00; body axis from the second central moments,
   theta = 0.5 atan2(2 mu11, mu20 - mu02); the third moment along the axis (skew) hints where the
   heavier head end is.

A merged blob (two animals touching) is split by :func:`split_blob`: pixels go to the nearest predicted
body axis (a line segment), then each part's centroid and axis are re-estimated; a few iterations
(k-lines, seeded with the predictions).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

_KERNEL = np.ones((3, 3), np.uint8)


@dataclass(slots=True)
class Blob:
    u: float  # centroid, image px (pixel centres at integers)
    v: float
    area_px: int
    theta: float  # image angle of the major axis, mod pi (atan2 in image coords, y down)
    major_px: float  # standard deviation along the major axis
    minor_px: float
    skew: float  # normalised third moment along (cos theta, sin theta)
    x0: int  # offset of ``weights`` in the image
    y0: int
    weights: np.ndarray  # darkness within the blob, 0 elsewhere (uint8, or float32 for split parts)
    touches_edge: bool = False
    mass: float = 0.0  # m00: darkness x area
    split_from: int = -1  # index of the seed target when this part comes from a split


def blob_from_weights(wts: np.ndarray, x0: int, y0: int, area_px: int, touches_edge: bool = False) -> Blob | None:
    m = cv2.moments(wts)
    m00 = m["m00"]
    if m00 <= 0:
        return None
    cu, cv = m["m10"] / m00, m["m01"] / m00
    a, b, c = m["mu20"] / m00, m["mu11"] / m00, m["mu02"] / m00
    theta = 0.5 * math.atan2(2 * b, a - c)
    common = math.sqrt(max(0.0, (a - c) ** 2 / 4 + b * b))
    l1 = max(0.0, (a + c) / 2 + common)
    l2 = max(0.0, (a + c) / 2 - common)
    ct, st = math.cos(theta), math.sin(theta)
    m3 = (m["mu30"] * ct**3 + 3 * m["mu21"] * ct * ct * st + 3 * m["mu12"] * ct * st * st + m["mu03"] * st**3) / m00
    skew = m3 / (l1**1.5) if l1 > 0 else 0.0
    return Blob(cu + x0, cv + y0, int(area_px), theta, math.sqrt(l1), math.sqrt(l2), skew, x0, y0, wts, touches_edge, m00)


def merge_rects(rects: list[list[int]]) -> list[list[int]]:
    """Union of overlapping rectangles [x1, y1, x2, y2] (repeated until none overlap)."""
    out = [list(r) for r in rects]
    merged = True
    while merged and len(out) > 1:
        merged = False
        for i in range(len(out)):
            a = out[i]
            for j in range(i + 1, len(out)):
                b = out[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    a[0], a[1], a[2], a[3] = min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3])
                    del out[j]
                    merged = True
                    break
            if merged:
                break
    return out


class Detector:
    """Finds blobs in a frame against a background model (controller.tracking.background)."""

    def __init__(self, threshold: float, min_area_px: float, max_area_px: float, factor: int = 1,
                 pad_px: int = 4) -> None:
        self.threshold = float(threshold)
        self.min_area_px = float(min_area_px)
        self.max_area_px = float(max_area_px)
        self.factor = max(1, int(factor))
        self.pad_px = int(pad_px)
        self._min_small = max(1.0, 0.3 * self.min_area_px / (self.factor * self.factor))

    # -- candidates on the subsampled difference ----------------------------------------------------
    def candidate_rects(self, frame: np.ndarray, bg) -> list[list[int]]:
        f = self.factor
        small = bg.subsample(frame)
        d = cv2.subtract(bg.small, small)
        _, m = cv2.threshold(d, self.threshold, 255, cv2.THRESH_BINARY)
        m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, _KERNEL)
        contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        h, w = frame.shape
        pad = self.pad_px + f
        rects = []
        for c in contours:
            x, y, cw, ch = cv2.boundingRect(c)
            if cw * ch < self._min_small:
                continue
            rects.append([max(0, x * f - pad), max(0, y * f - pad), min(w, (x + cw) * f + pad), min(h, (y + ch) * f + pad)])
        return merge_rects(rects)

    # -- full-resolution blobs in rectangles -------------------------------------------------------
    def blobs_in(self, frame: np.ndarray, bg_image: np.ndarray, rects: list[list[int]]) -> list[Blob]:
        out: list[Blob] = []
        H, W = frame.shape
        thr = self.threshold
        amin, amax = self.min_area_px, self.max_area_px
        for x1, y1, x2, y2 in rects:
            d = cv2.subtract(bg_image[y1:y2, x1:x2], frame[y1:y2, x1:x2])
            _, m = cv2.threshold(d, thr, 255, cv2.THRESH_BINARY)
            contours, _ = cv2.findContours(m, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
            rw, rh = x2 - x1, y2 - y1
            for c in contours:
                bx, by, bw, bh = cv2.boundingRect(c)
                if bw * bh < amin:
                    continue
                sub_m = m[by : by + bh, bx : bx + bw]
                if len(contours) > 1:  # keep only this contour's pixels
                    fill = np.zeros((bh, bw), np.uint8)
                    cv2.drawContours(fill, [c], -1, 255, -1, offset=(-bx, -by))
                    sub_m = cv2.bitwise_and(sub_m, fill)
                area = cv2.countNonZero(sub_m)
                if area < amin or area > amax:
                    continue
                wts = cv2.bitwise_and(d[by : by + bh, bx : bx + bw], sub_m)
                edge = (bx == 0 and x1 > 0) or (by == 0 and y1 > 0) or (bx + bw == rw and x2 < W) or (
                    by + bh == rh and y2 < H
                )
                b = blob_from_weights(wts, x1 + bx, y1 + by, area, edge)
                if b is not None:
                    out.append(b)
        return out

    def detect_full(self, frame: np.ndarray, bg) -> list[Blob]:
        return self.blobs_in(frame, bg.image, self.candidate_rects(frame, bg))


def split_blob(blob: Blob, seeds: list[tuple[float, float, float, float, float]], iterations: int = 4) -> list[Blob]:
    """Split a merged blob among ``seeds`` (u, v, du, dv, half_length_px): predicted centre, unit body axis
    and half body length of each animal in it. Returns one Blob per seed (same order; None-free: a seed that
    gets no pixel keeps a zero-area blob at its prediction and ``area_px`` 0)."""
    ys, xs = np.nonzero(blob.weights)
    wv = blob.weights[ys, xs].astype(np.float64)
    px = xs.astype(np.float64) + blob.x0
    py = ys.astype(np.float64) + blob.y0
    cur = [list(s) for s in seeds]
    k = len(cur)
    owner = np.zeros(len(px), np.int64)
    for _ in range(max(1, iterations)):
        dist = np.empty((k, len(px)))
        for j, (cu, cv, du, dv, hl) in enumerate(cur):
            rx, ry = px - cu, py - cv
            along = rx * du + ry * dv
            t = np.clip(along, -hl, hl)
            # distance to the body axis segment; ties (overlapping segments) go to the nearer centre
            dist[j] = (rx - t * du) ** 2 + (ry - t * dv) ** 2 + 0.1 * along * along
        owner = np.argmin(dist, 0)
        for j in range(k):
            sel = owner == j
            w = wv[sel]
            sw = w.sum()
            if sw <= 0:
                continue
            cu = float((px[sel] * w).sum() / sw)
            cv = float((py[sel] * w).sum() / sw)
            dx, dy = px[sel] - cu, py[sel] - cv
            a, b, c = (dx * dx * w).sum() / sw, (dx * dy * w).sum() / sw, (dy * dy * w).sum() / sw
            th = 0.5 * math.atan2(2 * b, a - c)
            du, dv = math.cos(th), math.sin(th)
            if du * cur[j][2] + dv * cur[j][3] < 0:  # keep the seed's sense
                du, dv = -du, -dv
            cur[j][0], cur[j][1], cur[j][2], cur[j][3] = cu, cv, du, dv
    parts = []
    h, w = blob.weights.shape
    for j in range(k):
        sel = owner == j
        wts = np.zeros((h, w), np.float32)
        wts[ys[sel], xs[sel]] = wv[sel]
        b = blob_from_weights(wts, blob.x0, blob.y0, int(sel.sum()), blob.touches_edge)
        if b is None:
            cu, cv = seeds[j][0], seeds[j][1]
            b = Blob(cu, cv, 0, math.atan2(seeds[j][3], seeds[j][2]), 0.0, 0.0, 0.0, blob.x0, blob.y0, wts)
        b.split_from = j
        parts.append(b)
    return parts


def anchor_ends(blob: Blob, seeds: list[tuple[float, float, float, float, float, float, float]]) -> list[tuple[float, float] | None]:
    """Centres of overlapping bodies from their free ends (the part of each body the other does not hide).

    ``seeds``: per body (u, v, du, dv, front_px, rear_px, half_width_px): predicted centre, unit heading
    in the image, the distances from the centroid to the snout and to the tail tip, and half the body width.
    For each body the pixels of the merged blob within 1.5 half widths of its predicted axis are projected
    onto it; the other body's centre lies ahead of it (or behind), so its rear end (or front end) is free:
    centre = free end + rear (or - front) along the axis, sideways the mean of the pixels near that end.
    None where no pixel is near the axis, or where the free end as predicted lies under the other body."""
    ys, xs = np.nonzero(blob.weights)
    px = xs.astype(np.float64) + blob.x0
    py = ys.astype(np.float64) + blob.y0
    out: list[tuple[float, float] | None] = []
    for j, (u, v, du, dv, front, rear, hw) in enumerate(seeds):
        rx, ry = px - u, py - v
        s = rx * du + ry * dv
        q = -rx * dv + ry * du
        near = np.abs(q) < 1.5 * hw
        if not near.any():
            out.append(None)
            continue
        ahead = sum(((o[0] - u) * du + (o[1] - v) * dv) for k, o in enumerate(seeds) if k != j)
        # the free end, as predicted; if another body's predicted axis covers it, it is not free after all
        # (a longer body lying over a shorter one hides it entirely): no estimate
        sign = -1.0 if ahead >= 0 else 1.0
        ex = u + sign * (rear if sign < 0 else front) * du
        ey = v + sign * (rear if sign < 0 else front) * dv
        covered = False
        for k, (ku, kv, kdu, kdv, kf, kr, khw) in enumerate(seeds):
            if k == j:
                continue
            t = min(max((ex - ku) * kdu + (ey - kv) * kdv, -kr), kf)
            if math.hypot(ex - ku - t * kdu, ey - kv - t * kdv) < khw + 1.0:
                covered = True
        if covered:
            out.append(None)
            continue
        sn = s[near]
        length = front + rear
        if ahead >= 0:
            end = float(sn.min())
            cs = end + rear
            region = near & (s < end + 0.3 * length)
        else:
            end = float(sn.max())
            cs = end - front
            region = near & (s > end - 0.3 * length)
        cq = float(q[region].mean()) if region.any() else 0.0
        out.append((u + cs * du - cq * dv, v + cs * dv + cq * du))
    return out
