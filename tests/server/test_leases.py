"""One driver per tank across services, and every stop reaches the service that drives the tank (issue
22, 2 and 3): two real services on a throw-away PostgreSQL database (tests/postgres_cluster.py).

- Room A serves ``default``, room B serves ``b1`` and runs a trial there; A restarted *without*
  ``--tanks`` (so it serves b1 too) leaves B's running trial alone, refuses to start another trial on b1
  (409 naming B), and an emergency stop, stop or abort of b1 sent to A reaches B.
- Two services that share the tank ``default`` (no ``--tanks``): the emergency stop sent to the one
  that does not run the trial ends it, as does the abort.
"""

from __future__ import annotations

import time

import pytest

from server.client import ClientError
from tests.support.server_process import ServerProcess, fast_config, unique, wait_for

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)

ESTOP_WITHIN_S = 1.0  # issue 22: a stop through another service reaches the tank within 1 s (plus the end)


def service(folder, db_url) -> ServerProcess:
    """A service of one room on ``db_url``, in real time (its trials run until stopped)."""
    folder.mkdir(parents=True, exist_ok=True)
    return ServerProcess(folder / "data", config=fast_config(folder), speed=1.0, extra_args=("--db", db_url))


def _err(fn, *a, **kw) -> tuple[int, str]:
    with pytest.raises(ClientError) as e:
        fn(*a, **kw)
    return e.value.status, str(e.value.detail)


def _running_trial(c, tank: str | None = None) -> dict:
    f = c.register_fish(unique("lease"))
    e = c.create_experiment(unique("lease"), "fixed", trial_duration_s=600)
    t = c.queue_trial(e["id"], f["id"], tank=tank)
    c.start(t["id"], tank=tank)
    return wait_for(lambda: (x := c.trial(t["id"]))["status"] == "running" and x, 30, "the trial running")


def _queued(c, tank: str | None = None) -> dict:
    f = c.register_fish(unique("lease"))
    e = c.create_experiment(unique("lease"), "fixed", trial_duration_s=600)
    return c.queue_trial(e["id"], f["id"], tank=tank)


def test_a_restart_without_tanks_leaves_the_other_rooms_trial_and_its_stops_reach_it(tmp_path, postgres):
    url = postgres.new_database()
    a = service(tmp_path / "room-a", url)
    a.extra_args = ("--db", url, "--tanks", "default")
    a.start()
    b = service(tmp_path / "room-b", url)
    b.extra_args = ("--db", url, "--tanks", "b1")
    try:
        with a.client() as ca:
            ca.request("POST", "/api/tanks", json={"name": "b1", "kind": "sim"})
        b.start()
        with b.client() as cb:
            t1 = _running_trial(cb, "b1")
        a.stop()
        a.extra_args = ("--db", url)  # restarted without --tanks: it serves every record, b1 too
        a.start()
        with a.client() as ca, b.client() as cb:
            assert "b1" in [x["name"] for x in ca.request("GET", "/api/tanks")]
            time.sleep(3.0)  # A's keeper looks for trials under expired leases every 2 s: none here
            assert cb.trial(t1["id"])["status"] == "running", cb.trial(t1["id"])
            # no second driver: a start of another trial on b1 through A is refused, naming B
            t2 = _queued(ca, "b1")
            status, detail = _err(ca.start, t2["id"], tank="b1")
            assert status == 409 and "driven by the service" in detail and f":{b.port}/" in detail, detail
            assert ca.trial(t2["id"])["status"] == "queued"
            # the emergency stop of b1 sent to A reaches B, which drives it
            sent = time.monotonic()
            answer = ca.estop("b1")
            took = time.monotonic() - sent
            assert answer["trial_id"] == t1["id"] and f":{b.port}/" in answer["driven_by"], answer
            assert cb.trial(t1["id"])["status"] == "stopped"
            print(f"emergency stop through the other service: answered in {took:.2f} s")
            # stop and abort of B's trial sent to A reach B too
            t3 = _running_trial(cb, "b1")
            assert ca.abort(t3["id"])["status"] == "aborted"
            t4 = _running_trial(cb, "b1")
            assert ca.stop(t4["id"])["status"] == "stopped"
            # once B's trial has ended, the lease is free: A may drive b1
            ca.start(t2["id"], tank="b1")
            assert ca.trial(t2["id"])["status"] == "running"
            status, detail = _err(cb.start, _queued(cb, "b1")["id"], tank="b1")
            assert status == 409 and f":{a.port}/" in detail, detail
            assert ca.abort(t2["id"])["status"] == "aborted"
    finally:
        a.stop()
        b.stop()


def test_the_emergency_stop_sent_to_the_other_service_of_a_shared_tank_ends_the_trial(tmp_path, postgres):
    url = postgres.new_database()
    a = service(tmp_path / "room-a", url).start()
    b = service(tmp_path / "room-b", url)
    try:
        b.start()
        with a.client() as ca, b.client() as cb:
            t = _running_trial(ca)
            sent = time.monotonic()
            answer = cb.estop("default")
            took = time.monotonic() - sent
            assert answer["trial_id"] == t["id"], answer
            ended = ca.trial(t["id"])
            assert ended["status"] == "stopped" and "emergency" in ended["end_reason"], ended
            print(f"emergency stop of the shared tank through the other service: {took:.2f} s")
            t = _running_trial(ca)
            assert cb.abort(t["id"])["status"] == "aborted"
            t = _running_trial(ca)
            status, detail = _err(cb.start, _queued(cb)["id"])
            assert status == 409 and f":{a.port}/" in detail and "running" in detail, detail
            assert cb.stop(t["id"])["status"] == "stopped"
    finally:
        a.stop()
        b.stop()


def test_a_service_killed_while_its_trial_runs_is_recovered_by_the_other_once_its_lease_expires(tmp_path, postgres):
    url = postgres.new_database()
    a = service(tmp_path / "room-a", url).start()
    b = service(tmp_path / "room-b", url)
    try:
        b.start()
        with b.client() as cb:
            t = _running_trial(a.client())
            a.kill()  # its heartbeat stops; the pid is dead on this host: the lease is free at once
            got = wait_for(lambda: (x := cb.trial(t["id"]))["status"] != "running" and x, 20,
                           "the other service to recover the trial")
            assert got["status"] == "interrupted", got
            t2 = _queued(cb)
            cb.start(t2["id"])  # and the tank is free for it
            assert cb.abort(t2["id"])["status"] == "aborted"
    finally:
        a.stop()
        b.stop()
