"""The fish's random draws in compiled code: controller.sim.draws.Draws over arrays (the same numbers
from the same Generator, in the same blocks)."""

from __future__ import annotations

import math

from controller.sim.engine.cache import compiled
from controller.sim.engine.layout import *  # noqa: F403 (the index constants)


@compiled
def _normal(rng, buf, idx):
    """controller.sim.draws.Draws.normal: the next of a block of rng.standard_normal(block)."""
    i = idx[0]
    if i >= buf.size:
        buf[:] = rng.standard_normal(buf.size)
        i = 0
    idx[0] = i + 1
    return buf[i]


@compiled
def _uniform(rng, buf, idx):
    """Draws.uniform: the next of a block of 1 - rng.random(block), in (0, 1]."""
    i = idx[1]
    if i >= buf.size:
        buf[:] = 1.0 - rng.random(buf.size)
        i = 0
    idx[1] = i + 1
    return buf[i]
