"""Two services (one per room) on one PostgreSQL database racing to start the same trials: exactly one
answers 200, the other 409 and starts no worker (tests/support/postgres_cluster.py gives the server)."""

from __future__ import annotations

import threading

import pytest

from tests.support.server_process import unique
from tests.server.test_databases import at_once, service

pytestmark = pytest.mark.integration  # real services on a throw-away PostgreSQL


def test_two_services_on_one_postgresql_never_start_a_trial_twice(tmp_path, postgres):
    url = postgres.new_database()
    a = service(tmp_path / "room-a", url)
    b = service(tmp_path / "room-b", url)
    failed: list[BaseException] = []

    def start_b() -> None:
        try:
            b.start()
        except BaseException as err:  # noqa: BLE001 - reported below, with the service's log
            failed.append(err)

    starting = threading.Thread(target=start_b)  # both rooms start at once (each migrates the database)
    starting.start()
    try:
        a.start()
    finally:
        starting.join(120)
    if failed:
        a.stop()
        raise AssertionError(f"room b did not start: {failed[0]}")
    try:
        with a.client() as ca, b.client() as cb:
            fs = [ca.register_fish(unique("race")) for _ in range(3)]
            e = ca.create_experiment(unique("race"), "fixed", trial_duration_s=600)
            trials = ca.queue_batch(e["id"], fish_ids=[f["id"] for f in fs])
            for t in trials:
                res = at_once([lambda: ca.start(t["id"]), lambda: cb.start(t["id"])])
                assert sorted(s for s, _ in res) == [200, 409], res
                winner = ca if res[0][0] == 200 else cb
                loser_dir = (b if winner is ca else a).data_dir
                assert "running" in str([d for s, d in res if s == 409][0]), res
                assert winner.trial(t["id"])["status"] == "running"
                left = list(loser_dir.glob(f"tracks/trial-{t['id']:05d}-*"))
                assert not left, f"the losing service started a worker: {left}"
                assert winner.abort(t["id"])["status"] == "aborted"
            assert [x["status"] for x in ca.trials(experiment_id=e["id"])] == ["aborted"] * 3
    finally:
        a.stop()
        b.stop()
