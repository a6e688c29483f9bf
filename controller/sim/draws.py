"""Random variates for the simulated fish, pre-drawn in blocks from one Generator.

The blocks and their positions are plain lists (``normals``, ``uniforms``, ``idx`` = [next normal, next
uniform]) advanced by the rules :func:`next_normal` and :func:`next_uniform`; the compiled engine runs the
same rules on arrays copied from them (its block refills are the array twins in controller/sim/engine/draws.py).
"""

from __future__ import annotations

import numpy as np

from controller.rules import rule, rule_with_twin


@rule_with_twin("controller.sim.engine.draws:refill_normals")
def refill_normals(rng, buf) -> None:
    """The next block of standard normals, in place."""
    buf[:] = rng.standard_normal(len(buf)).tolist()


@rule_with_twin("controller.sim.engine.draws:refill_uniforms")
def refill_uniforms(rng, buf) -> None:
    """The next block of uniforms in (0, 1] (1 - rng.random), in place."""
    buf[:] = (1.0 - rng.random(len(buf))).tolist()


@rule
def _next_of_block(rng, buf, idx, k: int) -> float:
    """The next variate of block k (0 normals, 1 uniforms) at position idx[k]; a new block when it is used up."""
    i = idx[k]
    if i >= len(buf):
        if k == 0:
            refill_normals(rng, buf)
        else:
            refill_uniforms(rng, buf)
        i = 0
    idx[k] = i + 1
    return buf[i]


@rule
def next_normal(rng, buf, idx) -> float:
    """The next standard normal of the block ``buf`` (idx[0] its position)."""
    return _next_of_block(rng, buf, idx, 0)


@rule
def next_uniform(rng, buf, idx) -> float:
    """The next uniform in (0, 1] of the block ``buf`` (idx[1] its position)."""
    return _next_of_block(rng, buf, idx, 1)


class Draws:
    """Normal and uniform variates pre-drawn in blocks from one Generator: deterministic and cheap."""

    __slots__ = ("rng", "normals", "uniforms", "idx")

    def __init__(self, rng: np.random.Generator, block: int = 4096) -> None:
        self.rng = rng
        self.normals = [0.0] * block
        self.uniforms = [0.0] * block
        self.idx = [block, block]  # both blocks used up: the first draw fills them

    def normal(self) -> float:
        return next_normal(self.rng, self.normals, self.idx)

    def uniform(self) -> float:
        """In (0, 1]."""
        return next_uniform(self.rng, self.uniforms, self.idx)
