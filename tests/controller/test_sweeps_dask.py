"""Sweeps on a real Dask cluster: a `dask scheduler` and two `dask worker` processes on 127.0.0.1.

A small study through `tankside study --scheduler` equals the run in one process; a worker killed in
the middle of a sweep: its chunk is rerun on the other worker and the result is complete and the same;
an unreachable scheduler: one line, exit 2.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from controller.config import load_config
from controller.insilico import TrialSpec, run_trials
from tests.support.server_process import fast_config, free_port, wait_for

BIN = Path(sys.executable).parent
DASK = BIN / "dask"
pytestmark = [pytest.mark.integration, pytest.mark.skipif(not DASK.exists(), reason="the dask command is not installed")]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    return subprocess.Popen([str(DASK), *args], stdout=log.open("w"), stderr=subprocess.STDOUT,
                            start_new_session=True)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """A scheduler and two single-threaded workers without nannies (a killed worker stays dead)."""
    tmp = tmp_path_factory.mktemp("dask")
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                    tmp / "scheduler.log")]
    try:
        from distributed import Client

        for i in range(2):
            procs.append(_start(["worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-nanny",
                                 "--no-dashboard", "--name", f"w{i}"], tmp / f"worker{i}.log"))
        client = wait_for(lambda: _connect(Client, address), timeout_s=30, what="the Dask scheduler")
        wait_for(lambda: len(client.scheduler_info()["workers"]) == 2, timeout_s=30, what="two Dask workers")
        yield {"address": address, "client": client, "workers": procs[1:], "tmp": tmp}
        client.close()
    finally:
        for p in procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


def _connect(Client, address):
    try:
        return Client(address, timeout="2s", set_as_default=False)
    except OSError:
        return None


def _tankside(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "server.cli", *args], capture_output=True, text=True, timeout=120)


def test_study_through_scheduler_equals_the_local_run(cluster, tmp_path):
    cfg = fast_config(tmp_path)
    common = ["study", "--experiment", "1", "--fish", "4", "--pretrials", "2", "--duration", "20", "--seed", "7",
              "--json", "--config", str(cfg)]
    remote = _tankside(*common, "--scheduler", cluster["address"], "--chunk", "1")
    assert remote.returncode == 0, remote.stderr
    local = _tankside(*common, "--workers", "1")
    assert local.returncode == 0, local.stderr
    r, loc = json.loads(remote.stdout), json.loads(local.stdout)
    assert r == loc
    assert r["results"]["N"] == {"competent": 2, "fixed": 2}
    assert r["reference"]["source"] == "pretrials"
    assert len(r["pretrial_results"]["trials"]) == 2


def test_a_killed_workers_chunk_is_rerun(cluster, tmp_path):
    cfg = load_config(fast_config(tmp_path, trial_duration_s=60.0))
    specs = [TrialSpec(i, "competent" if i % 2 == 0 else "random", 100 + i, None) for i in range(10)]
    victim = cluster["workers"][0]
    killed = []

    def kill_once(first, results):
        if not killed:
            os.killpg(victim.pid, signal.SIGKILL)  # the other chunks are still queued or running
            victim.wait(timeout=10)
            killed.append(first)

    # the Python engine: trials slow enough (~0.1 s) that the victim is in the middle of one when killed
    remote = run_trials(cfg, specs, client=cluster["client"], chunk=1, on_chunk=kill_once, engine="python")
    assert killed and victim.poll() is not None
    local = run_trials(cfg, specs, client=None, engine="python")
    assert [s["seed"] for s in remote] == list(range(100, 110))
    assert remote == local


def test_unreachable_scheduler_is_one_line_exit_2():
    port = free_port()  # nothing listens there
    out = _tankside("power", "--scheduler", f"tcp://127.0.0.1:{port}", "--n", "4", "--pool", "2")
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "cannot reach the Dask scheduler" in lines[0], out.stderr
