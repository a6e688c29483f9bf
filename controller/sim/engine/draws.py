"""The block refills of controller.sim.draws for arrays: the compiled twins of refill_normals and
refill_uniforms (the same numbers from the same Generator; numba's Generator methods give numpy's)."""

from __future__ import annotations


def refill_normals(rng, buf):
    buf[:] = rng.standard_normal(buf.size)


def refill_uniforms(rng, buf):
    buf[:] = 1.0 - rng.random(buf.size)
