"""Random variates for the simulated fish, pre-drawn in blocks from one Generator."""

from __future__ import annotations

import numpy as np


class Draws:
    """Normal and uniform variates pre-drawn in blocks from one Generator: deterministic and cheap."""

    __slots__ = ("_rng", "_block", "_normals", "_ni", "_uniforms", "_ui")

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        self._rng = rng
        self._block = block
        self._normals: list[float] = []
        self._ni = 0
        self._uniforms: list[float] = []
        self._ui = 0

    def normal(self) -> float:
        i = self._ni
        if i >= len(self._normals):
            self._normals = self._rng.standard_normal(self._block).tolist()
            i = 0
        self._ni = i + 1
        return self._normals[i]

    def uniform(self) -> float:
        """In (0, 1]."""
        i = self._ui
        if i >= len(self._uniforms):
            self._uniforms = (1.0 - self._rng.random(self._block)).tolist()
            i = 0
        self._ui = i + 1
        return self._uniforms[i]
