"""The tests' service launcher (tests/support/service_launcher.py): a service it forks is a process of its
own that behaves as `python -m server.cli serve` started fresh (its environment, folder, log, signals and
exit codes), and what needs a fresh interpreter gets one."""

from __future__ import annotations

import os
import signal
import subprocess

import psutil
import pytest

from tests.support import http
from tests.support import service_launcher
from tests.support.server_process import TOKEN, ServerProcess, fast_config

pytestmark = pytest.mark.integration  # starts services


def test_a_launched_service_is_its_own_process_with_its_folder_environment_and_log(tmp_path):
    srv = ServerProcess(tmp_path / "data", config=fast_config(tmp_path), env={"TANKSIDE_TOKEN": TOKEN})
    with srv:
        assert isinstance(srv.proc, service_launcher.LaunchedService)
        me = psutil.Process(srv.proc.pid)
        assert me.pid != os.getpid() and me.ppid() != os.getpid()  # forked by the launcher, not by this test
        assert me.cwd() == str(srv.data_dir)
        # the token from the environment (TANKSIDE_TOKEN) is in force: without it the API refuses a change
        assert http.post(srv.url + "/api/fish", json={"tag": "L1"}, timeout=5).status_code == 401
        assert http.post(srv.url + "/api/fish", json={"tag": "L1"}, headers={"Authorization": f"Bearer {TOKEN}"},
                          timeout=5).status_code == 201
        assert srv.proc.poll() is None
        # SIGTERM: uvicorn shuts down gracefully, then raises the signal again (as a fresh service does)
        assert srv.stop() == -signal.SIGTERM
    assert "serving on" in srv.log_path.read_text()
    assert srv.proc.poll() == -signal.SIGTERM and not psutil.pid_exists(me.pid)


@pytest.mark.parametrize("fresh", [False, True], ids=["launched", "fresh"])
def test_stopped_and_killed_services_report_what_popen_says(tmp_path, monkeypatch, fresh):
    if fresh:
        monkeypatch.setenv(service_launcher.FRESH_VARIABLE, "1")
    with ServerProcess(tmp_path / "a", config=fast_config(tmp_path)) as srv:
        assert isinstance(srv.proc, subprocess.Popen) == fresh
        with pytest.raises(subprocess.TimeoutExpired):
            srv.proc.wait(0.2)
        srv.kill()
        assert srv.proc.returncode == -signal.SIGKILL
        assert srv.proc.wait(0) == -signal.SIGKILL
    with ServerProcess(tmp_path / "b", config=fast_config(tmp_path)) as srv:
        srv.proc.terminate()
        assert srv.proc.wait(20) == -signal.SIGTERM


def test_a_service_that_cannot_start_exits_with_its_code_and_says_why(tmp_path):
    srv = ServerProcess(tmp_path / "data", config=fast_config(tmp_path), extra_args=("--sim-speed", "-1"))
    with pytest.raises(RuntimeError, match="exited with 2"):
        srv.start()
    assert "bad setting sim_speed" in srv.log_path.read_text()


@pytest.mark.parametrize("env", [{"LD_PRELOAD": ""}, {"PYTHONPATH": "x"}])
def test_an_environment_the_interpreter_reads_gets_a_fresh_interpreter(tmp_path, env):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), env=env) as srv:
        assert isinstance(srv.proc, subprocess.Popen)
        assert psutil.Process(srv.proc.pid).ppid() == os.getpid()
        assert srv.client().health()


def test_every_service_fresh_when_asked(tmp_path, monkeypatch):
    monkeypatch.setenv(service_launcher.FRESH_VARIABLE, "1")
    assert not service_launcher.launchable(ServerProcess(tmp_path / "d").command(), {})
    monkeypatch.delenv(service_launcher.FRESH_VARIABLE)
    assert service_launcher.launchable(ServerProcess(tmp_path / "d").command(), {"TANKSIDE_X": "1"})
    assert not service_launcher.launchable(["tankside", "serve"], {})
