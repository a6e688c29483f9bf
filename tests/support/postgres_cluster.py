"""A throw-away PostgreSQL server for tests: Debian's ``postgresql`` package (scripts/setup installs it),
``initdb`` into a temporary folder and ``pg_ctl start`` on a free port of 127.0.0.1, trust
authentication, fsync off; stopped and deleted at the end. As root (initdb refuses to run as root) the
cluster belongs to the ``postgres`` user and the binaries run through ``runuser``.

    cluster = PostgresCluster.start()      # or None + reason via PostgresCluster.unavailable()
    url = cluster.new_database()           # postgresql+psycopg://tankside@127.0.0.1:PORT/t_1
    cluster.stop()
"""

from __future__ import annotations

import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

USER = "tankside"


def _bindir() -> Path | None:
    for cand in sorted(glob.glob("/usr/lib/postgresql/*/bin"), reverse=True):
        if os.access(Path(cand) / "pg_ctl", os.X_OK):
            return Path(cand)
    found = shutil.which("pg_ctl")
    return Path(found).resolve().parent if found else None


def unavailable() -> str | None:
    """Why no cluster can be started here (None: it can)."""
    try:
        import psycopg  # noqa: F401
    except ImportError:
        return "psycopg is not installed (pip install 'tankside[postgres]')"
    if _bindir() is None:
        return "PostgreSQL's server binaries (Debian package postgresql) are not installed"
    if os.geteuid() == 0:
        try:
            pwd.getpwnam("postgres")
        except KeyError:
            return "running as root without a postgres user to own the cluster"
        if shutil.which("runuser") is None:
            return "running as root without runuser"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PostgresCluster:
    def __init__(self, folder: Path, port: int, bindir: Path, as_postgres: bool) -> None:
        self.folder, self.port, self.bindir, self.as_postgres = folder, port, bindir, as_postgres
        self._n = 0

    def _run(self, *cmd: str) -> subprocess.CompletedProcess:
        full = [str(self.bindir / cmd[0]), *cmd[1:]]
        if self.as_postgres:
            full = ["runuser", "-u", "postgres", "--", *full]
        return subprocess.run(full, capture_output=True, text=True, timeout=60, cwd=self.folder)

    @classmethod
    def start(cls) -> "PostgresCluster":
        bindir = _bindir()
        as_postgres = os.geteuid() == 0
        folder = Path(tempfile.mkdtemp(prefix="tankside-pg-"))
        if as_postgres:
            pw = pwd.getpwnam("postgres")
            os.chown(folder, pw.pw_uid, pw.pw_gid)
        c = cls(folder, _free_port(), bindir, as_postgres)
        r = c._run("initdb", "-D", str(folder / "data"), "-A", "trust", "-U", USER, "-E", "UTF8", "--no-sync")
        if r.returncode != 0:
            shutil.rmtree(folder, ignore_errors=True)
            raise RuntimeError(f"initdb failed: {r.stderr.strip()[-500:]}")
        r = c._pg_ctl_start()
        if r.returncode != 0:
            log = (folder / "server.log").read_text(errors="replace")[-800:] if (folder / "server.log").exists() else ""
            shutil.rmtree(folder, ignore_errors=True)
            raise RuntimeError(f"pg_ctl start failed: {r.stderr.strip()[-300:]} {log}")
        return c

    def _pg_ctl_start(self) -> subprocess.CompletedProcess:
        opts = (f"-p {self.port} -k {self.folder} -c listen_addresses=127.0.0.1 -c fsync=off "
                "-c synchronous_commit=off -c full_page_writes=off -c max_connections=200")
        return self._run("pg_ctl", "-D", str(self.folder / "data"), "-o", opts, "-l", str(self.folder / "server.log"),
                         "-w", "-t", "30", "start")

    def pause(self) -> None:
        """Stop the server (``pg_ctl stop -m fast``: connections are closed), keeping its data."""
        r = self._run("pg_ctl", "-D", str(self.folder / "data"), "-m", "fast", "-w", "-t", "30", "stop")
        if r.returncode != 0:
            raise RuntimeError(f"pg_ctl stop failed: {r.stderr.strip()[-300:]}")

    def resume(self) -> None:
        """Start the paused server again, on the same port."""
        r = self._pg_ctl_start()
        if r.returncode != 0:
            raise RuntimeError(f"pg_ctl start failed: {r.stderr.strip()[-300:]}")

    def url(self, database: str = "postgres") -> str:
        return f"postgresql+psycopg://{USER}@127.0.0.1:{self.port}/{database}"

    def new_database(self) -> str:
        """A fresh empty database on the cluster; its SQLAlchemy URL."""
        import psycopg

        self._n += 1
        name = f"t_{os.getpid()}_{self._n}"
        with psycopg.connect(f"host=127.0.0.1 port={self.port} user={USER} dbname=postgres", autocommit=True) as conn:
            conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def stop(self) -> None:
        self._run("pg_ctl", "-D", str(self.folder / "data"), "-m", "immediate", "-w", "stop")
        shutil.rmtree(self.folder, ignore_errors=True)
