"""tests/conftest.py: a test that starts a service, a browser or PostgreSQL and is not marked integration
is refused at collection; the modules with a slow test are collected first, each module's tests together.
Run on a scratch copy of the conftest in a pytest subprocess."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

CONFTEST = Path(__file__).resolve().parents[1] / "conftest.py"
MARKERS = '[pytest]\nmarkers =\n    integration: x\n    slow: x\n    wheel: x\n    browser: x\n'


def collect(folder: Path, modules: dict[str, str]) -> subprocess.CompletedProcess:
    shutil.copy(CONFTEST, folder / "conftest.py")
    (folder / "pytest.ini").write_text(MARKERS)
    for name, text in modules.items():
        (folder / name).write_text("import pytest\n\n@pytest.fixture\ndef server():\n    yield 1\n\n" + text)
    return subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                           "-p", "no:randomly", str(folder)], capture_output=True, text=True, cwd=folder, timeout=120,
                          env=os.environ | {"PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1"})  # no plugin needed: quick


def test_an_unmarked_test_that_asks_for_a_service_is_refused(tmp_path):
    r = collect(tmp_path, {"test_a.py": "def test_one(server):\n    pass\n",
                           "test_b.py": "pytestmark = pytest.mark.integration\n\ndef test_two(server):\n    pass\n"})
    assert r.returncode == 4, r.stdout + r.stderr
    assert "not marked integration" in r.stderr and "test_a.py" in r.stderr and "test_b.py" not in r.stderr


def test_modules_with_a_slow_test_come_first_and_stay_together(tmp_path):
    r = collect(tmp_path, {"test_a.py": "def test_a1():\n    pass\n\ndef test_a2():\n    pass\n",
                           "test_b.py": "def test_b1():\n    pass\n\n@pytest.mark.slow\ndef test_b2():\n    pass\n"})
    assert r.returncode == 0, r.stdout + r.stderr
    ids = [line for line in r.stdout.splitlines() if "::" in line]
    assert ids == ["test_b.py::test_b1", "test_b.py::test_b2", "test_a.py::test_a1", "test_a.py::test_a2"]


def test_the_browser_modules_come_together_between_the_others(tmp_path):
    browser = "pytestmark = pytest.mark.browser\n\n"
    r = collect(tmp_path, {"test_a.py": "def test_a():\n    pass\n",
                           "test_b.py": browser + "def test_b():\n    pass\n",
                           "test_c.py": "@pytest.mark.slow\ndef test_c():\n    pass\n",
                           "test_d.py": browser + "@pytest.mark.slow\ndef test_d():\n    pass\n",
                           "test_e.py": "def test_e():\n    pass\n"})
    assert r.returncode == 0, r.stdout + r.stderr
    ids = [line for line in r.stdout.splitlines() if "::" in line]
    # slow first (the browser one last of them), then the browser ones, then the rest in their order
    assert ids == ["test_c.py::test_c", "test_d.py::test_d", "test_b.py::test_b", "test_a.py::test_a",
                   "test_e.py::test_e"]
