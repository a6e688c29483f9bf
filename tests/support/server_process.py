"""A real Tankside service for tests: `tankside serve` as a process of its own on a free port, with its own
data folder (SQLite file migrated by Alembic at start), stopped (or SIGKILLed) by the test. The process is
forked by the test process's service launcher, which has imported the service once
(tests/support/service_launcher.py), or started fresh where the test's environment needs that.

    from tests.support.server_process import ServerProcess, fast_config
    with ServerProcess(tmp_path, config=fast_config(tmp_path)) as srv:
        srv.client().health()
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import httpx

from server.client import TanksideClient
from tests.support import http
from tests.support.service_launcher import launch

STARTUP_TIMEOUT_S = 60.0
DEFAULT_SPEED = 100.0
TOKEN = "test-token-1234"


def wait_for(pred, timeout_s: float = 30.0, what: str = "condition", poll_s: float = 0.05):
    """Poll ``pred`` until it gives something truthy (returned) or fail the test after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(poll_s)
    raise AssertionError(f"timed out waiting for {what}")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fast_config(folder: Path, **protocol) -> Path:
    """A controller configuration with a short timeline (short acclimatisation and trial)."""
    values = {"acclimatisation_s": 2.0, "trial_duration_s": 20.0, "experimenter_reaction_s": 0.5, **protocol}
    path = Path(folder) / "fast.toml"
    path.write_text("[protocol]\n" + "".join(f"{k} = {v!r}\n" for k, v in values.items()))
    return path


class ServerProcess:
    def __init__(self, data_dir: Path, *, config: Path | None = None, speed: float = DEFAULT_SPEED,
                 tank: str = "sim", token: str | None = None, host: str = "127.0.0.1",
                 port: int | None = None, extra_args: tuple[str, ...] = (), env: dict | None = None) -> None:
        self.data_dir = Path(data_dir)
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self.config = config
        self.speed = speed
        self.tank = tank
        self.token = token
        self.host = host
        self.port = port or free_port()
        self.extra_args = extra_args
        self.env = dict(env or {})  # TANKSIDE_* variables for the service (the test's own are not passed)
        self.proc: subprocess.Popen | None = None
        self.log_path = self.data_dir / "server.log"
        self.starts = 0

    @property
    def address(self) -> str:
        """Where to reach it: its host, or 127.0.0.1 when it listens on every address."""
        return "127.0.0.1" if self.host in ("0.0.0.0", "::") else self.host

    @property
    def url(self) -> str:
        return f"http://{self.address}:{self.port}"

    @property
    def ws_url(self) -> str:
        return f"ws://{self.address}:{self.port}/ws/live"

    def command(self) -> list[str]:
        cmd = [sys.executable, "-m", "server.cli", "serve", "--host", self.host, "--port", str(self.port),
               "--data", str(self.data_dir), "--tank", self.tank, "--sim-speed", str(self.speed),
               "--log-level", os.environ.get("TANKSIDE_TEST_LOG_LEVEL", "warning"), "--no-viewer"]
        if self.config is not None:
            cmd += ["--config", str(self.config)]
        if self.token is not None:
            cmd += ["--token", self.token]
        return cmd + list(self.extra_args)

    def start(self) -> "ServerProcess":
        env = {k: v for k, v in os.environ.items() if not k.startswith("TANKSIDE_")} | self.env
        self.starts += 1
        self.proc = launch(self.command(), self.log_path, env, self.data_dir, self.env)
        deadline = time.monotonic() + STARTUP_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                raise RuntimeError(f"the service exited with {self.proc.returncode}:\n{self.log_tail()}")
            try:
                if http.get(self.url + "/api/health", timeout=1.0).status_code == 200:
                    return self
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        self.kill()
        raise RuntimeError(f"the service did not answer within {STARTUP_TIMEOUT_S:.0f} s:\n{self.log_tail()}")

    def log_tail(self, n: int = 40) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-n:])
        except OSError:
            return "(no log)"

    def client(self, token: str | None = None) -> TanksideClient:
        return TanksideClient(self.url, token=token if token is not None else self.token)

    def stop(self, timeout_s: float = 20.0) -> int | None:
        """SIGTERM (graceful: uvicorn runs the lifespan's shutdown), SIGKILL if it hangs."""
        if self.proc is None or self.proc.poll() is not None:
            return None if self.proc is None else self.proc.returncode
        self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            return None

    def kill(self) -> None:
        """SIGKILL: the crash the service must survive."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(10)

    def __enter__(self) -> "ServerProcess":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()


def unique(prefix: str) -> str:
    """A name no other test of the module uses (modules share their server)."""
    global _counter
    _counter += 1
    return f"{prefix}-{_counter}-{os.getpid()}"


_counter = 0
