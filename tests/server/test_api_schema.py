"""Schemathesis against a real service: a fixed budget of generated requests (about 2,000, every
operation of the API document; the seed from the commit, printed, or TANKSIDE_SCHEMATHESIS_SEED) and every check: no 5xx, every status, content type
and body as documented, schema-invalid requests refused, schema-valid ones not refused with a 422, the
token enforced where the document says so, and 405 with the right Allow for other methods.

The service runs with a token and ``--reads-need-token``, so the bearer scheme the document declares
holds for every /api/ operation. A few fish, experiments and trials are made first, so that the
generated requests reach stored ids and not only 404s.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.support.server_process import TOKEN, ServerProcess, fast_config

MAX_EXAMPLES = 20  # per operation and phase: about 2,000 requests over the 30-odd operations
SEED = 20261215  # without git (an unpacked source tree)
ROOT = Path(__file__).resolve().parents[2]
SEED_VARIABLE = "TANKSIDE_SCHEMATHESIS_SEED"


def run_seed() -> int:
    """The seed of this run: TANKSIDE_SCHEMATHESIS_SEED if set (to rerun a failure exactly), else taken
    from the commit (its first 8 hex digits), so that each change explores new cases."""
    given = os.environ.get(SEED_VARIABLE)
    if given:
        return int(given)
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        head = ""
    return int(head[:8], 16) if len(head) >= 8 else SEED

pytestmark = [pytest.mark.integration, pytest.mark.slow, pytest.mark.skipif(shutil.which("schemathesis", path=str(Path(sys.executable).parent)) is None,
                                reason="schemathesis is not installed (pip install -e '.[dev]')")]


def test_the_api_is_what_its_document_says(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), token=TOKEN,
                       extra_args=("--reads-need-token",)) as srv, srv.client() as c:
        fish = [c.register_fish(f"st-{i}", arrived_on="2026-11-01") for i in range(6)]
        exp = c.create_experiment("st-experiment", "fixed", trial_duration_s=20)
        trials = c.queue_batch(exp["id"], fish_ids=[f["id"] for f in fish[:3]])
        c.start(trials[0]["id"])
        c.wait(trials[0]["id"], timeout_s=60)
        c.add_body_size(fish[0]["id"], 21.5)
        seed = run_seed()
        print(f"schemathesis seed {seed} (rerun exactly: {SEED_VARIABLE}={seed})")
        cmd = [str(Path(sys.executable).parent / "schemathesis"), "--config-file", str(ROOT / "tests" / "support" / "schemathesis.toml"),
               "run", f"{srv.url}/openapi.json",
               "--header", f"Authorization: Bearer {TOKEN}",  # every check: [checks] in schemathesis.toml
               "--max-examples", str(MAX_EXAMPLES), "--seed", str(seed), "--workers", "1",
               "--request-timeout", "30", "--no-shrink"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path,
                           env={**os.environ, "NO_COLOR": "1", "SCHEMATHESIS_HOOKS": "tests.support.schemathesis_hooks",
                                "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])})
        out = r.stdout + r.stderr
        summary = out[out.rfind("SUMMARY"):] if "SUMMARY" in out else out[-3000:]
        assert r.returncode == 0, (f"schemathesis found problems (seed {seed}; rerun: {SEED_VARIABLE}={seed}):\n"
                                   f"{out[-20000:]}")
        assert "generated" in summary
        assert c.health()["status"] == "ok"  # and the service still serves
