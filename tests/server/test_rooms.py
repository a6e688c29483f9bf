"""Two services (one per room) on one PostgreSQL database, each serving its own tanks (``--tanks``): a room
that restarts after a crash marks as interrupted only the trials of its own tanks, never the trial running
in the other room; the tank record ``default`` is made only when missing and changed only by the serve
options that were given, which the log says (tests/support/postgres_cluster.py gives the server)."""

from __future__ import annotations

import pytest

from server.client import ClientError
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # real services on a throw-away PostgreSQL

SPEED = 50.0


class NoTankOption(ServerProcess):
    """`tankside serve` without --tank (the other options as the test service's)."""

    def command(self) -> list[str]:
        cmd = super().command()
        i = cmd.index("--tank")
        return cmd[:i] + cmd[i + 2:]


def room(folder, url, *extra: str, cls=ServerProcess, tank: str = "sim-manual") -> ServerProcess:
    folder.mkdir(parents=True, exist_ok=True)
    return cls(folder / "data", config=fast_config(folder), speed=SPEED, tank=tank,
               extra_args=("--db", url, *extra))


def start_error(c, trial_id: int) -> tuple[int, str]:
    with pytest.raises(ClientError) as e:
        c.start(trial_id)
    return e.value.status, e.value.detail


def running(c, trial_id: int) -> dict:
    return wait_for(lambda: (t := c.trial(trial_id))["status"] == "running" and t, 20, f"trial {trial_id} running")


def test_a_room_restarting_recovers_only_its_own_tanks_and_keeps_the_default_tank(tmp_path, postgres):
    url = postgres.new_database()
    first = room(tmp_path / "setup", url).start()
    try:
        with first.client() as c:
            for name in ("a1", "b1"):
                c.create_tank(name, kind="sim-manual")
            assert c.get("/api/tanks/default")["kind"] == "sim-manual"
    finally:
        first.stop()

    a = room(tmp_path / "room-a", url, "--tanks", "default,a1")
    b = room(tmp_path / "room-b", url, "--tanks", "b1", tank="sim")
    a.start()
    b.start()
    try:
        with a.client() as ca, b.client() as cb:
            assert {t["name"] for t in ca.tanks()} == {"default", "a1"}
            assert [(t["name"], t["default"]) for t in cb.tanks()] == [("b1", True)]  # its only tank takes all
            assert ca.get("/api/tanks/default")["kind"] == "sim-manual"  # room b does not serve it: untouched
            fs = [ca.register_fish(unique("room")) for _ in range(2)]
            e = ca.create_experiment(unique("rooms"), "fixed", trial_duration_s=600)
            ta = ca.queue_trial(e["id"], fs[0]["id"], tank="a1")
            tb = cb.queue_trial(e["id"], fs[1]["id"], tank="b1")
            status, detail = start_error(cb, ta["id"])  # queued to room a's tank: room b does not start it
            assert status == 409 and "queued to tank a1, which this service does not run" in detail, detail
            assert ca.start(ta["id"])["tank"] == "a1"
            assert cb.start(tb["id"])["tank"] == "b1"  # the tank it is queued to, in room b
            running(ca, ta["id"])
            running(cb, tb["id"])

            b.kill()  # room b crashes while both trials run, and starts again
            b.start()
            with b.client() as cb2:
                t = cb2.trial(tb["id"])
                assert t["status"] == "interrupted" and "service stopped" in t["end_reason"], t
            assert ca.trial(ta["id"])["status"] == "running", "room b's restart interrupted room a's trial"
            assert ca.abort(ta["id"])["status"] == "aborted"
    finally:
        a.stop()
        b.stop()

    # the default tank is kept as stored by a service started without --tank ...
    keep = room(tmp_path / "room-c", url, cls=NoTankOption).start()
    try:
        with keep.client() as c:
            assert c.get("/api/tanks/default")["kind"] == "sim-manual"
    finally:
        keep.stop()
    assert "updated from the serve options" not in keep.log_path.read_text()
    # ... and changed by the options given, which the log says
    change = room(tmp_path / "room-d", url, tank="sim").start()
    try:
        with change.client() as c:
            assert c.get("/api/tanks/default")["kind"] == "sim"
    finally:
        change.stop()
    assert "tank default updated from the serve options given: kind 'sim-manual' -> 'sim'" in change.log_path.read_text()
