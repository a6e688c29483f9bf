"""The model's rules that both engines run: small pure functions in numba's nopython subset.

A function marked :func:`rule` is an ordinary Python function: the per-step classes (SimulatedGuppy,
SimulatedRobot, the behaviour, ScoreState) call it as it is. The compiled engine (controller.sim.engine)
registers every marked function with numba (``register_jitable``) when it is imported, so the compiled
trial calls the same source, compiled. Nothing here imports numba: marking costs nothing where the engine
is not used.

What a rule may use: floats, ints, bools, tuples, ``math``, and other rules (called by their module-level
name). The files that define rules are part of the compiled engine's cache key (controller/sim/engine/cache.py):
changing any of them recompiles the engine.

:func:`rule_with_twin` marks a rule whose compiled form is another function with the same result, for the
one case where numba's built-in differs from CPython's in the last bit (``math.hypot``, whose twin is
CPython's algorithm, controller/sim/engine/hypot.py).
"""

from __future__ import annotations

RULES: list = []  # the marked functions, in the order their modules were imported
LAYOUTS: list = []  # records whose field order is an array layout of the compiled engine
TWINS: dict = {}  # rule -> "module:function" the engine compiles in its place


def rule(fn):
    """Mark ``fn`` as a rule both engines run (see the module docstring)."""
    RULES.append(fn)
    return fn


def layout(cls):
    """Mark a record (NamedTuple) whose field order is an array layout of the compiled engine: its file is
    part of the engine's cache key."""
    LAYOUTS.append(cls)
    return cls


def rule_with_twin(twin: str):
    """Mark a rule whose compiled engine runs ``twin`` ("module:function", the same results written for
    numba) instead; the model does not import the twin's module."""

    def mark(fn):
        RULES.append(fn)
        TWINS[fn] = twin
        return fn

    return mark
