"""The C allocator's share of the service's memory (glibc, Linux; docs/service.md "Memory").

Most of what the service's RSS grew by under generated requests was not Python objects (tracemalloc
traced +9 MB while the RSS grew by over 100 MB) but memory glibc's malloc had been given back and
kept: each thread that allocates while another holds the main arena gets an arena of its own (up to
8 per core), every request thread, tank writer thread, trial reader thread and figure render leaves
freed pages in its arena, and a freed page inside an arena stays resident until ``malloc_trim``.

So the service itself, at start and before its threads exist:

- limits the arenas to :data:`ARENAS` (``mallopt(M_ARENA_MAX, 2)``, what ``MALLOC_ARENA_MAX=2`` does;
  a value given in the environment is left as it is), and
- gives freed pages back to the system (``malloc_trim(0)``) at most every :data:`TRIM_EVERY_S` after a
  request (:class:`TrimAfterRequests`), a few ms each on a 2-core machine.

Elsewhere (not glibc) both are no-ops and report ``None``.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import logging
import os
import time
from pathlib import Path

log = logging.getLogger("tankside.memory")

ARENAS = 2
TRIM_EVERY_S = 5.0
M_ARENA_MAX = -8  # glibc's malloc.h
VARIABLE = "MALLOC_ARENA_MAX"
OFF_VARIABLE = "TANKSIDE_MALLOC_DEFAULTS"  # =1: glibc's defaults (benchmarks/soak_memory.py --glibc-defaults, --compare)

_libc = None
state = {"arena_max": None, "trims": 0}


def _glibc():
    global _libc
    if _libc is None:
        try:
            lib = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
            lib.mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
            lib.malloc_trim.argtypes = [ctypes.c_size_t]
            lib.fopen.restype = ctypes.c_void_p
            lib.fopen.argtypes = [ctypes.c_char_p, ctypes.c_char_p]
            lib.fclose.argtypes = [ctypes.c_void_p]
            lib.malloc_info.argtypes = [ctypes.c_int, ctypes.c_void_p]
            _libc = lib
        except (OSError, AttributeError):  # not glibc (musl, macOS): nothing to tune
            _libc = False
    return _libc or None


def defaults_kept() -> bool:
    return os.environ.get(OFF_VARIABLE) == "1"


def limit_arenas(arenas: int = ARENAS) -> int | None:
    """At most ``arenas`` malloc arenas from now on (call before threads start); the limit in force, None
    where it cannot be set. ``MALLOC_ARENA_MAX`` in the environment wins (glibc read it at start)."""
    lib = _glibc()
    if lib is None or defaults_kept():
        return None
    given = os.environ.get(VARIABLE)
    if given:
        state["arena_max"] = int(given) if given.isdigit() else None
        return state["arena_max"]
    if lib.mallopt(M_ARENA_MAX, arenas) != 1:
        log.warning("mallopt(M_ARENA_MAX, %d) refused: the allocator keeps its default arenas", arenas)
        return None
    state["arena_max"] = arenas
    return arenas


def trim() -> bool:
    """Give the pages malloc holds free back to the system; True if any were."""
    lib = _glibc()
    if lib is None:
        return False
    state["trims"] += 1
    return bool(lib.malloc_trim(0))


class TrimAfterRequests:
    """Pure ASGI middleware: after an HTTP request, ``malloc_trim`` in a worker thread if the last one is
    older than :data:`TRIM_EVERY_S` (so a burst of requests trims once, an idle service not at all)."""

    def __init__(self, app) -> None:
        self.app = app
        self.enabled = _glibc() is not None and not defaults_kept()
        self._last = time.monotonic()

    async def __call__(self, scope, receive, send) -> None:
        await self.app(scope, receive, send)
        if self.enabled and scope["type"] == "http" and time.monotonic() - self._last >= TRIM_EVERY_S:
            self._last = time.monotonic()
            from anyio import to_thread

            await to_thread.run_sync(trim)


def arenas_in_use() -> int | None:
    """The malloc arenas of this process, as glibc's own ``malloc_info`` lists them (one ``<heap>`` each)."""
    lib = _glibc()
    if lib is None:
        return None
    import tempfile

    with tempfile.NamedTemporaryFile(prefix="tankside-malloc-", suffix=".xml") as f:
        fp = lib.fopen(f.name.encode(), b"w")
        if not fp:
            return None
        lib.malloc_info(0, fp)
        lib.fclose(fp)
        return Path(f.name).read_text().count("<heap nr=")


def sizes() -> dict:
    """What GET /api/health/memory reports of the allocator."""
    return {"arenas": arenas_in_use(), "arena_max": state["arena_max"], "trims": state["trims"],
            "trim_every_s": TRIM_EVERY_S}
