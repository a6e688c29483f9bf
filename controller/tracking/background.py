"""The background model: the tank without the animals.

Started as the per-pixel median of sampled frames (animals move, so each pixel shows the floor in most
of them), then updated slowly with every frame outside the animals: each frame visits one horizontal
stripe of rows (``background_stripes`` of them) and blends it in with weight ``background_rate``, leaving
out rectangles around the tracked bodies. The per-frame cost is constant and small, so the update never
makes a control step late. A subsampled copy (every ``factor``-th pixel) serves the full-frame detection.
"""

from __future__ import annotations

import cv2
import numpy as np


class BackgroundError(ValueError):
    pass


def median_background(frames: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of the frames (uint8, all of one shape)."""
    if not frames:
        raise BackgroundError("no frames to build the background from")
    shape = frames[0].shape
    for f in frames:
        if f.shape != shape or f.dtype != np.uint8:
            raise BackgroundError(f"background frames differ in size or type: {f.shape} {f.dtype} vs {shape} uint8")
    stack = np.stack(frames, 0)
    return np.median(stack, axis=0).astype(np.uint8)


class BackgroundModel:
    def __init__(self, image: np.ndarray, *, rate: float = 0.02, stripes: int = 25, factor: int = 1) -> None:
        if image.ndim != 2 or image.dtype != np.uint8:
            raise BackgroundError("the background must be a 2-D uint8 (grey) image")
        self.image = np.ascontiguousarray(image).copy()
        self._acc = self.image.astype(np.float32)
        self.rate = float(rate)
        h = self.image.shape[0]
        self.stripes = max(1, min(int(stripes), h))
        self._stripe = 0
        self.factor = 1
        self.small = self.image
        self.set_factor(factor)

    @classmethod
    def from_frames(cls, frames: list[np.ndarray], **kw) -> "BackgroundModel":
        return cls(median_background(frames), **kw)

    @property
    def shape(self) -> tuple[int, int]:
        return self.image.shape

    def subsample(self, img: np.ndarray) -> np.ndarray:
        """Every factor-th pixel of ``img`` (the same pixels as the subsampled background)."""
        f = self.factor
        if f == 1:
            return img
        h, w = img.shape
        return cv2.resize(img, ((w + f - 1) // f, (h + f - 1) // f), interpolation=cv2.INTER_NEAREST)

    def set_factor(self, factor: int) -> None:
        self.factor = max(1, int(factor))
        self.small = self.subsample(self.image)

    def update(self, frame: np.ndarray, exclude_px: list[tuple[int, int, int, int]] = ()) -> None:
        """Blend one stripe of ``frame`` into the background, except inside ``exclude_px`` rectangles
        (x1, y1, x2, y2) around the animals."""
        if self.rate <= 0:
            return
        h, w = self.image.shape
        f = self.factor
        rows = -(-h // self.stripes)
        rows = -(-rows // f) * f  # stripes aligned to the subsampling grid
        y1 = self._stripe * rows
        self._stripe = (self._stripe + 1) % self.stripes
        if y1 >= h:
            return
        y2 = min(h, y1 + rows)
        mask = None
        for x1, ry1, x2, ry2 in exclude_px:
            if ry2 <= y1 or ry1 >= y2:
                continue
            if mask is None:
                mask = np.full((y2 - y1, w), 255, np.uint8)
            mask[max(ry1, y1) - y1 : min(ry2, y2) - y1, max(0, x1) : max(0, x2)] = 0
        acc = self._acc[y1:y2]
        cv2.accumulateWeighted(frame[y1:y2], acc, self.rate, mask)
        stripe = self.image[y1:y2]
        stripe[:] = cv2.convertScaleAbs(acc)  # rounded and saturated
        if f > 1:
            self.small[y1 // f : (y2 + f - 1) // f] = self.subsample(stripe)
