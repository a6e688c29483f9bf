"""The block refills of controller.sim.draws for arrays: the compiled twins of refill_normals and
refill_uniforms (the same numbers from the same Generator; numba's Generator methods give numpy's)."""

from __future__ import annotations


def refill_normals(rng, buf):
    drawn = rng.standard_normal(buf.size)
    for i in range(buf.size):  # not buf[:] = ...: see controller.behaviour.carefulness.reset_chi
        buf[i] = drawn[i]


def refill_uniforms(rng, buf):
    drawn = rng.random(buf.size)
    for i in range(buf.size):
        buf[i] = 1.0 - drawn[i]
