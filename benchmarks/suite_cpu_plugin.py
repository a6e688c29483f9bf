"""pytest plugin of benchmarks/suite_cpu.py: each test process writes the module it is running to
``$TANKSIDE_SUITE_CPU_DIR/current-<worker>`` (the sampler charges every process under that worker to it), its
process id to ``pid-<worker>`` and, at
its end, when each module started and ended (``spans-<worker>.json``, seconds since the epoch)."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import pytest

_OUT = Path(os.environ.get("TANKSIDE_SUITE_CPU_DIR", "."))
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "main")
_spans: dict[str, list[float]] = {}
# the worker's own process: xdist sets PYTEST_XDIST_WORKER after the exec, so /proc/<pid>/environ, where the
# sampler finds the worker of every process it starts, does not show it
(_OUT / f"pid-{_WORKER}").write_text(str(os.getpid()))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    module = item.nodeid.split("::")[0]
    (_OUT / f"current-{_WORKER}").write_text(module)
    _spans.setdefault(module, [time.time(), 0.0])
    yield
    _spans[module][1] = time.time()


def pytest_sessionfinish(session):
    (_OUT / f"spans-{_WORKER}.json").write_text(json.dumps(_spans))
