"""Compiling the engine and its on-disk cache, keyed on every source file the engine compiles.

numba's ``cache=True`` keys a function's cache on the file that defines it (a hash of that file): a
change in a rule of another file that the function calls (controller.rules) would leave the old machine
code in use. :class:`EngineCacheLocator` is put first among numba's cache locators and applies only to the
functions compiled through :func:`compiled`: their source stamp is one hash of every file of the engine
package and every file that defines a rule (:func:`engine_sources`), with the field order of every record
that lays out its arrays (:func:`layout_signature`), so a change in any of them recompiles the whole engine
at its next use. The cache lives in ``NUMBA_CACHE_DIR`` when that is set, else in a
``__pycache__/tankside-engine`` folder next to the engine (or, when that is not writable, in the temporary
folder).
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib
import importlib.util
import os
import tempfile

from numba import njit
from numba.core import caching, config
from numba.extending import overload, register_jitable

from controller.rules import RULES, TWINS

_ENGINE_DIR = os.path.dirname(os.path.abspath(__file__))
_COMPILED: set = set()  # the Python functions compiled through compiled()
_REGISTERED: set = set()  # the rules already made known to numba


def register_rules() -> None:
    """Make every marked rule (controller.rules) callable from compiled code: ``register_jitable``, or an
    overload running its twin."""
    for fn in RULES:
        if fn in _REGISTERED:
            continue
        _REGISTERED.add(fn)
        twin = TWINS.get(fn)
        if twin is None:
            register_jitable(fn)
        else:
            overload(fn, jit_options={"nopython": True}, strict=False)(_returning(_twin(twin)))


def _twin(name: str):
    module, _, function = name.partition(":")
    return getattr(importlib.import_module(module), function)


def _returning(impl):
    def typer(*args):
        return impl

    return typer


# the model's files the engine compiles from (rules, their twins, the records of its layouts), declared here
# so that the cache key does not depend on what happens to be imported when numba asks for it;
# tests/controller/sim/test_engine_cache.py checks that every rule and record the engine uses is in one of them
MODEL_SOURCES = (
    "controller.behaviour.approach",
    "controller.behaviour.carefulness",
    "controller.behaviour.lead",
    "controller.behaviour.milling",
    "controller.geometry",
    "controller.metrics",
    "controller.robot.pid",
    "controller.robot.simulated",
    "controller.rules",
    "controller.sim.draws",
    "controller.sim.guppy",
    "controller.sim.guppy_formulas",
    "controller.sim.guppy_records",
    "controller.sim.hard_core",
    "controller.sim.replica_following",
    "controller.sim.start_box",
)


def engine_sources() -> list[str]:
    """Every source file the engine compiles: the engine package's modules and :data:`MODEL_SOURCES` (the
    files defining rules and their twins, and the records whose field orders are the engine's layouts)."""
    files = {os.path.join(_ENGINE_DIR, n) for n in os.listdir(_ENGINE_DIR) if n.endswith(".py")}
    for name in MODEL_SOURCES:
        files.add(os.path.abspath(importlib.util.find_spec(name).origin))
    return sorted(files)


def layout_signature() -> bytes:
    """The field names, in order, of every record whose fields are an array layout of the engine
    (controller/sim/engine/layout.py: the guppy's records and TRIAL_RECORDS, and every ``@layout`` record):
    numba freezes the layout's index constants, and some of these records live in files outside the key
    (controller/timeline.py, controller/behaviour/machine.py ...), so a reordered field must change the key too."""
    from controller.rules import LAYOUTS
    from controller.sim.engine import layout

    for name in MODEL_SOURCES:  # every ``@layout`` record registered, whatever this process imported so far
        importlib.import_module(name)
    records = {*layout.TRIAL_RECORDS, layout.GuppyParams, layout.GuppyState, *LAYOUTS}
    # sorted: LAYOUTS is in import order, which differs between processes (a key that did would make the
    # processes of one run invalidate each other's cache and compile the engine again and again)
    return repr(sorted((r.__module__, r.__qualname__, tuple(r._fields)) for r in records)).encode()


def source_stamp(paths: list[str] | None = None) -> str:
    """One hash of the contents of ``paths`` (default :func:`engine_sources`; names relative to the package
    root) and of :func:`layout_signature`."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(_ENGINE_DIR)))
    h = hashlib.sha256()
    h.update(layout_signature())
    for path in engine_sources() if paths is None else paths:
        h.update(os.path.relpath(path, root).encode())
        with open(path, "rb") as f:
            h.update(hashlib.sha256(f.read()).digest())
    return h.hexdigest()


_STAMP: list = []


def _process_stamp() -> str:
    """The stamp of the sources as this process first meets the engine, kept for the process: a file edited
    while the process runs does not get its new stamp attached to code compiled from the old one."""
    if not _STAMP:
        _STAMP.append(source_stamp())
    return _STAMP[0]


class EngineCacheLocator(caching._CacheLocator):
    """numba cache locator of the engine's functions (only those): stamp = :func:`source_stamp`."""

    def __init__(self, py_func, py_file, path):
        self._lineno = py_func.__code__.co_firstlineno
        self._path = path

    def get_cache_path(self):
        return self._path

    def get_source_stamp(self):
        return _process_stamp()

    def get_disambiguator(self):
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func, py_file):
        if py_func not in _COMPILED:
            return None
        for path in cache_folders(py_file):
            self = cls(py_func, py_file, path)
            try:
                self.ensure_cache_path()
            except OSError:
                continue
            return self
        raise RuntimeError(f"no writable cache folder for the engine's {py_func.__qualname__}")


def cache_folders(py_file: str) -> list[str]:
    """Where the cache of the functions of ``py_file`` may live, first choice first: ``NUMBA_CACHE_DIR``, else
    ``__pycache__/tankside-engine`` beside the file; then the temporary folder."""
    sub = caching._CacheLocator.get_suitable_cache_subpath(py_file)
    if config.CACHE_DIR:
        first = os.path.join(config.CACHE_DIR, sub)
    else:
        first = os.path.join(os.path.dirname(py_file), "__pycache__", "tankside-engine")
    return [first, os.path.join(tempfile.gettempdir(), f"tankside-engine-{os.getuid()}", sub)]


@contextlib.contextmanager
def compile_lock():
    """Held while a process compiles the engine or loads it from the cache (its first trial): processes that
    start together (the test workers, a Dask sweep's workers on a fresh install) then wait for the one that
    compiles and load what it wrote, instead of each compiling the same code (20-45 s of CPU each). An
    exclusive ``flock`` on ``compile.lock`` in the engine's cache folder; no lock where there is no flock
    (Windows) or no writable folder."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    lock = None
    for folder in cache_folders(os.path.join(_ENGINE_DIR, "trial.py")):
        try:
            os.makedirs(folder, exist_ok=True)
            lock = open(os.path.join(folder, "compile.lock"), "a")
            break
        except OSError:
            continue
    if lock is None:
        yield
        return
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


if EngineCacheLocator not in caching.CacheImpl._locator_classes:
    caching.CacheImpl._locator_classes.insert(0, EngineCacheLocator)


def compiled(fn):
    """``fn`` compiled by numba (nopython, cached under the engine's key); the rules registered first."""
    register_rules()
    _COMPILED.add(fn)
    return njit(cache=True)(fn)


def inlined(fn):
    """:func:`compiled`, and inlined into its callers (numba IR): the per-step parts of the trial, whose
    calls would otherwise cost more than their work."""
    register_rules()
    _COMPILED.add(fn)
    return njit(cache=True, inline="always")(fn)
