"""Start the tests' services without importing the service again each time.

A service start costs about 2.5 s of CPU, most of it importing FastAPI, SQLAlchemy, Alembic, NumPy and the
controller; the suite starts over a hundred services on two cores. So each test process keeps one
launcher: a process that has imported the service once (``PRELOAD``) and forks a child for each service a
test starts. The child is a real service process like any other: it sets the command's environment,
working folder and log, runs ``server.cli.main`` with the command's arguments (uvicorn on its own port,
its own SQLite file migrated by Alembic, its own trial workers) and exits as ``python -m server.cli``
would; the test signals it by its pid and the launcher reports its exit code.

Only services whose command is ``python -m server.cli ...`` and whose extra environment holds nothing
but ``TANKSIDE_*`` variables are launched this way: an ``LD_PRELOAD`` fault library, a ``PYTHONPATH``
or any other variable the interpreter reads at its start needs a fresh interpreter, and gets one
(``subprocess.Popen``), as does every service when ``TANKSIDE_TEST_FRESH_SERVICES=1``.

    proc = launch(["python", "-m", "server.cli", "serve", ...], log_path, env, cwd)   # Popen-like
    proc.pid; proc.poll(); proc.wait(10); proc.terminate(); proc.kill()

Run as ``python -m tests.support.service_launcher SOCKET``: it prints ``ready`` once it has imported the
service, then serves one JSON line per connection (``{"argv", "env", "cwd", "log"}``), answering
``pid N`` and, when the child ends, ``exit CODE`` (negative: killed by that signal, as Popen says). It
exits when its standard input closes (the test process is gone).
"""

from __future__ import annotations

import atexit
import importlib
import json
import os
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

# What `tankside serve` imports up to its first trial (python -X importtime): the launcher imports it once.
PRELOAD = ["server.cli", "server.app", "server.commands", "uvicorn", "uvicorn.main", "uvicorn.loops.auto",
           "uvicorn.protocols.http.auto", "uvicorn.protocols.websockets.auto", "uvicorn.lifespan.on",
           "alembic.command", "alembic.config", "alembic.runtime.migration", "alembic.script", "mako.template",
           "sqlite3", "controller.sim.world", "controller.hardware.world", "controller.hardware.trial",
           "controller.tracking.tracker", "controller.behaviour", "controller.metrics", "controller.pacing",
           "server.memory_debug", "cv2"]
FRESH_VARIABLE = "TANKSIDE_TEST_FRESH_SERVICES"  # =1: every service in a fresh interpreter (Popen)
READY_TIMEOUT_S = 120.0
REAP_EVERY_S = 0.02


# --- the launcher process ------------------------------------------------------------------------------

def _serve(sock_path: str) -> None:
    for name in PRELOAD:
        importlib.import_module(name)
    if threading.active_count() != 1:  # a fork would copy a half-held lock of another thread
        print(f"not ready: importing the service started {threading.active_count() - 1} threads", flush=True)
        return
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(sock_path)
    listener.listen(16)
    print("ready", flush=True)
    children: dict[int, socket.socket] = {}
    stdin = sys.stdin.fileno()
    while True:
        readable, _, _ = select.select([listener, stdin], [], [], REAP_EVERY_S)
        _reap(children)
        if stdin in readable and not os.read(stdin, 4096):
            return  # the test process has gone; its services are on their own now
        if listener not in readable:
            continue
        conn, _ = listener.accept()
        request = json.loads(conn.makefile("r").readline())
        pid = os.fork()
        if pid == 0:  # the service: leaves this loop for good through SystemExit
            listener.close()
            for other in children.values():
                other.close()
            sys.exit(_run_service(conn, request))
        children[pid] = conn
        conn.sendall(f"pid {pid}\n".encode())


def _reap(children: dict[int, socket.socket]) -> None:
    while children:
        try:
            pid, status = os.waitpid(-1, os.WNOHANG)
        except ChildProcessError:
            return
        if pid == 0:
            return
        conn = children.pop(pid, None)
        if conn is not None:
            try:
                conn.sendall(f"exit {os.waitstatus_to_exitcode(status)}\n".encode())
            except OSError:
                pass
            conn.close()


def _run_service(conn: socket.socket, request: dict) -> int:
    """In the forked child: become the service ``python -m server.cli ARGS`` would start."""
    conn.close()
    for sig in (signal.SIGTERM, signal.SIGCHLD):  # as the interpreter left them (SIGPIPE stays ignored)
        signal.signal(sig, signal.SIG_DFL)
    signal.signal(signal.SIGINT, signal.default_int_handler)
    null = os.open(os.devnull, os.O_RDONLY)
    os.dup2(null, 0)
    log = os.open(request["log"], os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    os.dup2(log, 1)
    os.dup2(log, 2)
    os.close(null)
    os.close(log)
    os.chdir(request["cwd"])
    sys.path[0] = request["cwd"]  # as `python -m` puts the working folder first
    os.environ.clear()
    os.environ.update(request["env"])
    cli = importlib.import_module("server.cli")
    sys.modules["__main__"] = cli  # as under `python -m server.cli` (what multiprocessing's spawn re-imports)
    sys.argv = [cli.__file__, *request["argv"]]
    return cli.main(request["argv"])


# --- the test process's side ---------------------------------------------------------------------------

class LaunchedService:
    """A service the launcher forked: the parts of ``subprocess.Popen`` the tests use."""

    def __init__(self, args: list[str], conn: socket.socket, pid: int) -> None:
        self.args = args
        self.pid = pid
        self.returncode: int | None = None
        self._conn = conn
        self._buffer = b""

    def _read_exit(self, timeout_s: float | None) -> int | None:
        if self.returncode is not None:
            return self.returncode
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not select.select([self._conn], [], [], left)[0]:
                return None
            chunk = self._conn.recv(256)
            self._buffer += chunk
            if b"\n" in self._buffer or not chunk:
                break
        self._conn.close()
        line = self._buffer.decode().strip()
        if line.startswith("exit "):
            self.returncode = int(line.split()[1])
        else:  # the launcher died before the service: whether it lives is all that is known
            self.returncode = None if _alive(self.pid) else -signal.SIGKILL
        return self.returncode

    def poll(self) -> int | None:
        return self._read_exit(0.0)

    def wait(self, timeout: float | None = None) -> int:
        code = self._read_exit(timeout)
        if code is None:
            raise subprocess.TimeoutExpired(self.args, timeout)
        return code

    def send_signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                os.kill(self.pid, sig)
            except ProcessLookupError:
                pass

    def terminate(self) -> None:
        self.send_signal(signal.SIGTERM)

    def kill(self) -> None:
        self.send_signal(signal.SIGKILL)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


class _Launcher:
    def __init__(self) -> None:
        self.folder = tempfile.mkdtemp(prefix="tankside-launcher-")
        self.sock_path = os.path.join(self.folder, "socket")
        env = {k: v for k, v in os.environ.items() if not k.startswith("TANKSIDE_")}
        root = Path(__file__).resolve().parents[2]
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.support.service_launcher", self.sock_path],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, cwd=root)
        ready = select.select([self.proc.stdout], [], [], READY_TIMEOUT_S)[0]
        line = self.proc.stdout.readline().decode().strip() if ready else "no answer"
        if line != "ready":
            self.close()
            raise RuntimeError(f"the service launcher did not start: {line}")
        atexit.register(self.close)

    def launch(self, argv: list[str], log: Path, env: dict, cwd: Path) -> LaunchedService:
        conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        conn.connect(self.sock_path)
        conn.sendall((json.dumps({"argv": argv, "env": env, "cwd": str(cwd), "log": str(log)}) + "\n").encode())
        answer = b""
        while not answer.endswith(b"\n"):
            chunk = conn.recv(64)
            if not chunk:
                raise RuntimeError("the service launcher closed the connection before forking")
            answer += chunk
        return LaunchedService(argv, conn, int(answer.split()[1]))

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.close()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(10)
        try:
            os.unlink(self.sock_path)
            os.rmdir(self.folder)
        except OSError:
            pass


_launcher: _Launcher | None = None
_launcher_pid: int | None = None


def launchable(command: list[str], extra_env: dict) -> bool:
    """Whether the launcher can start this command: the service, with only TANKSIDE_* variables added."""
    return (os.environ.get(FRESH_VARIABLE) != "1" and command[:3] == [sys.executable, "-m", "server.cli"]
            and all(k.startswith("TANKSIDE_") for k in extra_env))


def launch(command: list[str], log: Path, env: dict, cwd: Path, extra_env: dict):
    """Start ``command`` (a service): forked by this test process's launcher when it can be, else Popen.
    ``env`` is the whole environment of the service, ``extra_env`` what the test added to its own."""
    global _launcher, _launcher_pid
    if launchable(command, extra_env):
        if _launcher is None or _launcher_pid != os.getpid() or _launcher.proc.poll() is not None:
            _launcher, _launcher_pid = _Launcher(), os.getpid()
        return _launcher.launch(command[3:], log, env, cwd)
    with open(log, "ab") as out:
        return subprocess.Popen(command, stdout=out, stderr=subprocess.STDOUT, env=env, cwd=cwd)


if __name__ == "__main__":
    _serve(sys.argv[1])
