"""The compiled engine's on-disk cache never runs old code (issue 21): its key is every source file the
engine compiles (controller/sim/engine/cache.py), so a rule changed after a warm run is compiled anew and
both engines still agree; processes that start together compile it once."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from controller.sim import compiled_trial

pytestmark = pytest.mark.skipif(not compiled_trial.available(), reason="numba is not installed")

ROOT = Path(__file__).resolve().parents[3]  # the repository (tests/controller/sim/ is three below)

# one short trial in both engines, printed as JSON (run in a fresh interpreter each time)
_TRIAL = """
import json
from controller.config import load_config
from controller.insilico import TrialSpec, run_trial
cfg = load_config(overrides={"protocol": {"trial_duration_s": 40.0, "acclimatisation_s": 2.0}})
spec = TrialSpec(0, "competent", 12, None)
fast = run_trial(cfg, spec, engine="compiled")
slow = run_trial(cfg, spec, engine="python")
import controller.sim.guppy_formulas as f
from controller.sim.engine import trial
compiled_here = sum(trial.run_trial.stats.cache_misses.values()) > 0  # compiled, not loaded from the cache
print(json.dumps({"compiled": fast, "python": slow, "formulas": f.__file__, "compiled_here": compiled_here}))
"""


ENGINE_CACHE = Path("controller", "sim", "engine", "__pycache__", "tankside-engine")  # without NUMBA_CACHE_DIR


def _run(copy: Path, processes: int = 1) -> list[dict]:
    """The trial in ``processes`` fresh interpreters started together on the copy."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("NUMBA_")}
    env.update(PYTHONPATH=str(copy))
    runs = [subprocess.Popen([sys.executable, "-c", _TRIAL], cwd=copy, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True) for _ in range(processes)]
    out = []
    for p in runs:
        stdout, stderr = p.communicate(timeout=900)
        assert p.returncode == 0, stderr[-3000:]
        out.append(json.loads(stdout.strip().splitlines()[-1]))
    return out


@pytest.mark.slow  # 30-45 s: a cold compile of the engine
def test_a_changed_rule_after_a_warm_run_is_compiled_anew(tmp_path):
    copy = tmp_path / "src"
    shutil.copytree(ROOT / "controller", copy / "controller", ignore=shutil.ignore_patterns("__pycache__"))
    cache = copy / ENGINE_CACHE
    from controller.sim.engine.cache import compile_lock

    with compile_lock():  # scripts/test compiles the checkout's engine beside the suite's start: wait for it
        if (ROOT / ENGINE_CACHE).is_dir():  # the checkout's warm cache: same sources, same key
            shutil.copytree(ROOT / ENGINE_CACHE, cache, ignore=shutil.ignore_patterns("compile.lock"))
    (warm,) = _run(copy)  # loads the copied cache, or compiles and fills it
    assert warm["formulas"].startswith(str(copy))
    assert warm["compiled"] == warm["python"]
    assert any(cache.rglob("*.nbi")), "the engine wrote no cache"
    formulas = copy / "controller" / "sim" / "guppy_formulas.py"
    text = formulas.read_text()
    old = "    return (1.0 - wariness) * (1.0 - unease) ** power\n"
    assert text.count(old) == 1
    formulas.write_text(text.replace(old, "    return 0.0\n"))  # calm = 0: no interest in the replica
    both = _run(copy, processes=2)  # two at once, as test workers or a sweep's workers start
    for changed in both:
        assert changed["compiled"] == changed["python"]  # the compiled engine runs the new formula too
        assert changed["python"] != warm["python"]  # and the change matters to this trial
    # one compiled it; the other waited for it (cache.compile_lock) and loaded what it wrote
    assert sorted(r["compiled_here"] for r in both) == [False, True]


def test_every_compiled_function_is_keyed_on_its_file():
    """Every function the engine's modules call from compiled code is the engine's own (compiled through
    cache.compiled) or a marked rule, and the file of each is in the cache key."""
    import inspect
    import pkgutil
    import types

    from numba.core.registry import CPUDispatcher

    import controller.sim.engine as engine
    from controller.rules import RULES
    from controller.sim.engine import cache

    from controller.rules import LAYOUTS, TWINS

    sources = set(cache.engine_sources())
    for info in pkgutil.iter_modules(engine.__path__):
        mod = __import__(f"controller.sim.engine.{info.name}", fromlist=["_"])
        for name, obj in vars(mod).items():
            if isinstance(obj, CPUDispatcher):
                assert obj.py_func in cache._COMPILED, (info.name, name)
                assert os.path.abspath(inspect.getfile(obj.py_func)) in sources
            elif (isinstance(obj, types.FunctionType) and obj.__module__.startswith("controller.")
                  and not obj.__module__.startswith("controller.sim.engine")):  # the engine's own: in the key
                assert obj in RULES, f"{info.name}.{name} is neither compiled nor a rule"
                assert os.path.abspath(inspect.getfile(obj)) in sources
    for fn in RULES:  # every rule, every twin and every record's file is in the key
        assert os.path.abspath(inspect.getfile(fn)) in sources, fn
    for twin in TWINS.values():
        assert str(ROOT / (twin.partition(":")[0].replace(".", "/") + ".py")) in sources
    for cls in LAYOUTS:
        assert os.path.abspath(inspect.getfile(cls)) in sources, cls
    assert str(ROOT / "controller" / "sim" / "guppy_formulas.py") in sources
    assert str(ROOT / "controller" / "robot" / "simulated.py") in sources


def test_the_stamp_follows_every_source(tmp_path):
    from controller.sim.engine import cache

    files = cache.engine_sources()
    assert cache.source_stamp() == cache.source_stamp(files)
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n")
    b.write_text("y = 2\n")
    stamp = cache.source_stamp([str(a), str(b)])
    b.write_text("y = 3\n")  # the second of two files changes: a new stamp
    assert cache.source_stamp([str(a), str(b)]) != stamp


def test_a_reordered_layout_record_changes_the_stamp(monkeypatch):
    """Some records that lay out the engine's arrays live outside the key's files (TimelineParams in
    controller/timeline.py ...): their field order is in the stamp itself."""
    from typing import NamedTuple

    from controller.sim.engine import cache, layout

    before = cache.source_stamp()
    first = layout.TRIAL_RECORDS[0]
    swapped = NamedTuple(first.__name__, [(n, float) for n in reversed(first._fields)])
    swapped.__module__, swapped.__qualname__ = first.__module__, first.__qualname__
    monkeypatch.setattr(layout, "TRIAL_RECORDS", (swapped, *layout.TRIAL_RECORDS[1:]))
    assert cache.source_stamp() != before
    monkeypatch.undo()
    assert cache.source_stamp() == before


@pytest.mark.parametrize("first", ["controller.behaviour.machine", "controller.sim.guppy_records", "server.app"])
def test_the_key_does_not_depend_on_what_a_process_imported_first(first):
    """Processes of one run import the model's modules in different orders (a service, a command, a test
    worker): the key is the same in all of them, or they would invalidate each other's cache and each
    compile the engine again (about 20 s of CPU each)."""
    from controller.sim.engine import cache

    code = f"import {first}\nfrom controller.sim.engine import cache\nprint(cache.source_stamp())"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == cache.source_stamp()
