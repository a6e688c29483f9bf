"""Faults through a real service: a database locked by another program, a full data disk and a killed
trial worker. In each, nothing the service acknowledged is lost: the trial ends with its status, events
and summary stored once the fault clears, writes refused meanwhile answer a JSON 503 that says they can
be retried, and the service keeps serving throughout. (A killed service: tests/server/test_crash.py.)

The full disk comes two ways: a small tmpfs that is really filled (where this machine lets the test
mount one), and everywhere a write-refusing layer preloaded into the service (tests/support/faults/full_disk.c:
its writes to the disk's folder answer ENOSPC while the test says the disk is full)."""

from __future__ import annotations

import os
import shutil
import sqlite3
import subprocess
import time
from pathlib import Path

import psutil
import pytest

from controller.tracks import read_track
from tests.support import http
from tests.support.faults import build_full_disk, full_disk_env
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

SPEED = 25.0  # a 20 s trial (after 2 s in the box and the emergence) takes a few seconds


def _server(tmp_path: Path, env: dict | None = None, **kw) -> ServerProcess:
    # a write waits 1 s for a locked database (not 10), so that the test is quick
    # the prompts come early, so that the fish leaves the start box within seconds
    cfg = fast_config(tmp_path, lid_prompt_after_s=3.0, box_prompt_after_s=3.0)
    return ServerProcess(tmp_path / "data", config=cfg, speed=SPEED,
                         env={"TANKSIDE_DB_TIMEOUT_S": "1", **(env or {})}, **kw)


def _one_trial(c, duration_s: float = 20.0) -> dict:
    f = c.register_fish(unique("fault"))
    e = c.create_experiment(unique("fault-exp"), "fixed", trial_duration_s=duration_s)
    return c.queue_trial(e["id"], fish_id=f["id"])


def _track_of(srv: ServerProcess, trial_id: int) -> Path:
    return next((srv.data_dir / "tracks").glob(f"trial-{trial_id:05d}-*.hdf5"))


class Lock:
    """Another program holding the SQLite file with BEGIN EXCLUSIVE."""

    def __init__(self, path: Path) -> None:
        self.con = sqlite3.connect(path, isolation_level=None, timeout=10)
        self.con.execute("BEGIN EXCLUSIVE")

    def release(self) -> None:
        self.con.execute("ROLLBACK")
        self.con.close()


def test_a_locked_database_delays_but_loses_no_end_and_no_event(tmp_path):
    with _server(tmp_path) as srv, srv.client() as c:
        a = _one_trial(c)
        b = _one_trial(c)
        c.start(a["id"])
        lock = Lock(srv.data_dir / "tankside.sqlite")
        try:
            # the trial runs on, its events and its end wait for the database; the service keeps serving
            t0 = time.monotonic()
            live = wait_for(lambda: (lambda s: s if s["end_pending"] else None)(c.live()), 30, "the end pending")
            assert live["trial"]["id"] == a["id"] and not live["running"]
            assert http.get(srv.url + "/api/health").json()["running_trial_id"] == a["id"]
            r = http.post(f"{srv.url}/api/trials/{b['id']}/start")
            assert r.status_code == 409 and "not stored yet" in r.json()["detail"], r.text
            r = http.post(srv.url + "/api/fish", json={"tag": "during-the-lock"})
            assert r.status_code == 503 and "locked" in r.json()["detail"] and "retry" in r.json()["detail"]
            assert r.headers["retry-after"]
            assert http.get(srv.url + "/api/fish").status_code == 200  # reads still work
            assert http.post(f"{srv.url}/api/trials/{a['id']}/stop", timeout=30).status_code == 503
            assert time.monotonic() - t0 < 30
        finally:
            lock.release()
        done = c.wait(a["id"], timeout_s=30)
        assert done["status"] == "completed" and done["summary"] is not None and done["ended_at"]
        # every event the controller recorded in the track is stored, once
        track = read_track(_track_of(srv, a["id"]))
        want = sorted((round(float(e.t_s), 3), e.type) for e in track.events)
        got = sorted((round(e["t_s"], 3), e["type"]) for e in done["events"] if e["type"] != "note")
        assert got == want and len(want) >= 4
        assert c.health()["running_trial_id"] is None
        assert not [f for f in c.list_fish() if f["tag"] == "during-the-lock"]  # the refused write stored nothing
        # and the tank takes the next trial
        c.start(b["id"])
        assert c.wait(b["id"], timeout_s=60)["status"] == "completed"


def test_stop_and_abort_work_while_the_database_is_locked(tmp_path):
    with _server(tmp_path) as srv, srv.client() as c:
        a = _one_trial(c, duration_s=600.0)
        c.start(a["id"])
        wait_for(lambda: c.live()["last"], 30, "the first telemetry")
        lock = Lock(srv.data_dir / "tankside.sqlite")
        try:
            t0 = time.monotonic()
            r = http.post(f"{srv.url}/api/trials/{a['id']}/stop", timeout=60)
            assert r.status_code == 503, r.text
            assert "ended" in r.json()["detail"] and "locked" in r.json()["detail"]
            assert time.monotonic() - t0 < 15  # not the 30 s of before
            # another trial cannot start meanwhile (the ended trial's end is not stored yet) ...
            other = http.post(f"{srv.url}/api/trials/{a['id'] + 1}/start")
            assert other.status_code in (404, 409, 503)
            # ... and the ended trial can still be aborted: it is then stored as aborted
            r = http.post(f"{srv.url}/api/trials/{a['id']}/abort", timeout=60)
            assert r.status_code == 503
        finally:
            lock.release()
        done = wait_for(lambda: (lambda t: t if t["status"] != "running" else None)(c.trial(a["id"])), 30, "stored")
        assert done["status"] == "aborted" and done["ended_at"]
        assert c.health()["running_trial_id"] is None
        b = _one_trial(c)
        c.start(b["id"])
        assert c.wait(b["id"], timeout_s=60)["status"] == "completed"


def _workers(srv: ServerProcess) -> list[psutil.Process]:
    """The trial workers: children of the service's fork server (grandchildren of the service)."""
    out = []
    for child in psutil.Process(srv.proc.pid).children():
        out += child.children()
    return out


def test_a_killed_worker_ends_the_trial_interrupted_and_the_tank_goes_on(tmp_path):
    with _server(tmp_path) as srv, srv.client() as c:
        a = _one_trial(c, duration_s=600.0)
        c.start(a["id"])
        c.note(a["id"], "before the kill")
        wait_for(lambda: ((c.live()["last"] or {}).get("trial_time_s") or 0) > 3, 60, "the trial stage")
        time.sleep(1.5)  # one track flush after that
        workers = wait_for(lambda: _workers(srv), 10, "the worker process")
        for w in workers:
            w.kill()
        done = c.wait(a["id"], timeout_s=30)
        assert done["status"] == "interrupted" and "worker ended unexpectedly" in done["end_reason"]
        assert done["summary"] is not None  # analysed from the track
        assert "before the kill" in [e["text"] for e in done["events"]]
        assert c.health()["status"] == "ok" and c.health()["running_trial_id"] is None
        b = _one_trial(c)
        c.start(b["id"])
        assert c.wait(b["id"], timeout_s=60)["status"] == "completed"


# A full disk: ``path`` holds the database; ``env`` goes into the service's environment; the test calls
# ``fill()`` and ``free()``.

class Tmpfs:
    """A 24 MB tmpfs, filled with a file of zeros until a write fails."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.env: dict[str, str] = {}

    def fill(self) -> None:
        with open(self.path / "filler", "wb") as f:
            block = b"\0" * (1 << 20)
            try:
                while True:
                    f.write(block)
                    f.flush()
            except OSError:
                pass

    def free(self) -> None:
        (self.path / "filler").unlink(missing_ok=True)


class PreloadedFullDisk:
    """A folder whose writes fail with ENOSPC in the service while the flag file exists (full_disk.c)."""

    def __init__(self, path: Path, lib: Path, flag: Path) -> None:
        self.path = path
        self.env = full_disk_env(lib, path, flag)
        self.flag = flag

    def fill(self) -> None:
        self.flag.touch()

    def free(self) -> None:
        self.flag.unlink(missing_ok=True)


@pytest.fixture(scope="session")
def full_disk_library(tmp_path_factory) -> Path:
    return build_full_disk(tmp_path_factory.mktemp("full-disk-lib"))


def _mount_tmpfs(mnt: Path) -> str | None:
    """Mount a 24 MB tmpfs on ``mnt`` (needs root and a kernel that allows it); why not, if it failed."""
    if os.environ.get("TANKSIDE_TEST_NO_MOUNT"):  # to see the suite as on a machine that cannot mount
        return "TANKSIDE_TEST_NO_MOUNT is set"
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=24m", "tmpfs", str(mnt)], capture_output=True)
    return None if r.returncode == 0 else ((r.stderr.decode(errors="replace").strip().splitlines() or [""])[0]
                                           or f"mount exited with {r.returncode}")


@pytest.fixture(params=["tmpfs", "preload"])
def full_disk(request, tmp_path):
    """A full data disk: a real tmpfs where the test can mount one (else skipped), and everywhere the
    write-refusing layer preloaded into the service."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if request.param == "preload":
        fault = PreloadedFullDisk(disk, request.getfixturevalue("full_disk_library"), tmp_path / "disk-full")
        try:
            yield fault
        finally:
            fault.free()
        return
    why = _mount_tmpfs(disk)
    if why is not None:
        pytest.skip(f"cannot mount a tmpfs here ({why}); the preload variant covers the full disk")
    try:
        yield Tmpfs(disk)
    finally:
        subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_a_full_disk_delays_but_loses_no_end_and_no_event(tmp_path, full_disk):
    db_path = full_disk.path / "tankside.sqlite"
    with _server(tmp_path, env=full_disk.env, extra_args=("--db", f"sqlite:///{db_path}")) as srv, \
            srv.client() as c:
        a = _one_trial(c)
        try:
            c.start(a["id"])
            full_disk.fill()
            live = wait_for(lambda: (lambda s: s if s["end_pending"] else None)(c.live()), 30, "the end pending")
            assert live["trial"]["id"] == a["id"] and not live["running"]
            assert http.get(srv.url + "/api/health").json()["running_trial_id"] == a["id"]
            r = http.post(srv.url + "/api/fish", json={"tag": "on-a-full-disk", "notes": "x" * 2000})
            assert r.status_code == 503 and "full" in r.json()["detail"] and "retry" in r.json()["detail"], r.text
            assert r.headers["retry-after"]
            assert http.get(srv.url + "/api/fish").status_code == 200  # reads still work
            assert http.get(srv.url + "/api/health").status_code == 200
        finally:
            full_disk.free()
        done = c.wait(a["id"], timeout_s=30)
        assert done["status"] == "completed" and done["summary"] is not None and done["ended_at"]
        # every event the controller recorded in the track is stored, once
        track = read_track(_track_of(srv, a["id"]))
        want = sorted((round(float(e.t_s), 3), e.type) for e in track.events)
        got = sorted((round(e["t_s"], 3), e["type"]) for e in done["events"] if e["type"] != "note")
        assert got == want and len(want) >= 4
        assert c.health()["running_trial_id"] is None
        assert not [f for f in c.list_fish() if f["tag"] == "on-a-full-disk"]  # the refused write stored nothing
        # and the tank takes the next trial
        b = _one_trial(c)
        c.start(b["id"])
        assert c.wait(b["id"], timeout_s=60)["status"] == "completed"
    shutil.rmtree(tmp_path / "data", ignore_errors=True)
