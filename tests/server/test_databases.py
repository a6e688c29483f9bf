"""The service on both databases it supports: the embedded SQLite file and a real PostgreSQL server (a
throw-away cluster, tests/support/postgres_cluster.py). Scheduling and alternation, a fish or a trial never taken
twice under concurrent requests, crash recovery; the migrations both ways on PostgreSQL; an unreachable
database at start is one line and exit 2. Two services on one PostgreSQL: tests/server/test_two_rooms.py."""

from __future__ import annotations

import subprocess
import sys
import threading
import time

import pytest

from server.client import ClientError
from tests.support.server_process import ServerProcess, fast_config, free_port, unique
from tests.support.server_process import wait_for as shared_wait_for

pytestmark = pytest.mark.integration  # real services on SQLite and a throw-away PostgreSQL

SPEED = 100.0


def wait_for(pred, timeout_s: float = 60.0, what: str = "condition"):
    return shared_wait_for(pred, timeout_s, what, poll_s=0.05)


@pytest.fixture(params=["sqlite", "postgresql"])
def db_url(request) -> str | None:
    """None: the service's default SQLite file in its data folder; else a fresh PostgreSQL database."""
    if request.param == "sqlite":
        return None
    return request.getfixturevalue("postgres").new_database()


def service(folder, db_url, **kw) -> ServerProcess:
    folder.mkdir(parents=True, exist_ok=True)
    extra = ("--db", db_url) if db_url else ()
    return ServerProcess(folder / "data", config=fast_config(folder), speed=SPEED, extra_args=extra, **kw)


def at_once(calls) -> list[tuple[int, object]]:
    """Run the calls in threads released together; (HTTP status, body or detail) of each."""
    barrier = threading.Barrier(len(calls))
    out: list = [None] * len(calls)

    def run(i, fn):
        barrier.wait()
        try:
            out[i] = (200, fn())
        except ClientError as err:
            out[i] = (err.status, err.detail)

    threads = [threading.Thread(target=run, args=(i, fn)) for i, fn in enumerate(calls)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    return out


def test_scheduling_alternation_never_twice_and_crash_recovery(tmp_path, db_url):
    srv = service(tmp_path, db_url)
    srv.start()
    clients = [srv.client() for _ in range(8)]
    try:
        c = clients[0]
        fs = [c.register_fish(unique("fish"), arrived_on=f"2026-11-0{i + 1}") for i in range(6)]
        e = c.create_experiment(unique("exp"), "fixed", trial_duration_s=3)
        # the due list is oldest first; a batch alternates the modes
        ts = c.queue_batch(e["id"], count=4)
        assert [t["fish_id"] for t in ts] == [f["id"] for f in fs[:4]]
        assert [t["mode"] for t in ts] == ["competent", "fixed", "competent", "fixed"]
        # eight requests queue the same fish at the same moment: one wins, the others are told why
        f5 = fs[4]
        res = at_once([lambda k=k: clients[k].queue_trial(e["id"], fish_id=f5["id"]) for k in range(8)])
        assert sorted(s for s, _ in res) == [200] + [409] * 7, res
        assert [t["fish_id"] for t in c.trials(experiment_id=e["id"])].count(f5["id"]) == 1
        # six requests start the same trial at the same moment: it starts once
        t1 = ts[0]
        res = at_once([lambda k=k: clients[k].start(t1["id"]) for k in range(6)])
        assert sorted(s for s, _ in res) == [200] + [409] * 5, res
        done = c.wait(t1["id"], timeout_s=60)
        assert done["status"] == "completed" and done["summary"] is not None
        # a queued trial aborted before it started frees its fish and does not count for the balance.
        # Rule (docs/api.md "Mode alternation"): after every removal the queued trials' modes are given again
        # in queue order after the trials that ran: t1 competent (completed), then t3 fixed, t4 competent,
        # the fish-5 trial fixed; two each, the last fixed, so the next one is competent
        assert c.abort(ts[1]["id"])["status"] == "aborted"
        exp = c.experiment(e["id"])
        queued = c.trials(status="queued", experiment_id=e["id"])
        assert [(t["fish_id"], t["mode"]) for t in queued] == [(fs[2]["id"], "fixed"), (fs[3]["id"], "competent"),
                                                               (f5["id"], "fixed")], exp["counts"]
        assert exp["next_mode"] == "competent", exp["counts"]
        again = c.queue_trial(e["id"], fish_id=ts[1]["fish_id"])
        assert again["mode"] == "competent" and again["status"] == "queued"

        # crash recovery: a long trial runs, the service is SIGKILLed and started again on the same database
        long = c.create_experiment(unique("crash"), "inverse", trial_duration_s=600)
        t_run = c.queue_trial(long["id"], fish_id=fs[5]["id"])
        c.start(t_run["id"])
        c.note(t_run["id"], "before the crash")
        wait_for(lambda: ((c.live()["last"] or {}).get("trial_time_s") or 0) > 3, what="the trial stage")
        time.sleep(2.0)  # the track is flushed every second
        srv.kill()  # no shutdown code runs
        srv.start()
        with srv.client() as c2:
            t = c2.trial(t_run["id"])
            assert t["status"] == "interrupted" and t["track_available"]
            assert t["summary"] is not None and t["summary"]["duration_s"] > 3
            assert ("note", "before the crash") in [(x["type"], x["text"]) for x in t["events"]]
            assert c2.trial(again["id"])["status"] == "queued" and c2.health()["running_trial_id"] is None
            assert c2.trial(t1["id"])["status"] == "completed"
            c2.start(again["id"])
            assert c2.abort(again["id"])["status"] == "aborted"
    finally:
        for cl in clients:
            cl.close()
        srv.stop()


def test_migrations_run_both_ways_on_postgresql(postgres):
    """Upgrade gives the models' schema (columns, types, indexes), downgrade to base removes it, upgrade again."""
    from alembic.autogenerate import compare_metadata
    from alembic.runtime.migration import MigrationContext
    from sqlalchemy import inspect

    from server import db
    from server.models import SQLModel

    url = postgres.new_database()
    db.upgrade(url)
    engine = db.make_engine(url)
    try:
        with engine.connect() as conn:
            assert compare_metadata(MigrationContext.configure(conn, opts={"compare_type": True}),
                                    SQLModel.metadata) == []
        indexes = {i["name"]: i for i in inspect(engine).get_indexes("trial")}
        assert indexes["uq_trial_fish_held"]["unique"] and indexes["uq_trial_one_running"]["unique"]
        db.downgrade(url, "base")
        assert db.current_revision(url) is None
        inspect(engine).clear_cache()
        assert not {"fish", "trial", "experiment"} & set(inspect(engine).get_table_names())
        db.upgrade(url)
        assert db.current_revision(url) is not None
    finally:
        engine.dispose()


def test_an_unreachable_database_at_start_is_one_line_and_exit_2(tmp_path):
    pytest.importorskip("psycopg", reason="psycopg is not installed (pip install 'tankside[postgres]')")
    port = free_port()
    url = f"postgresql+psycopg://lab:s3cret@127.0.0.1:{port}/tankside"
    r = subprocess.run([sys.executable, "-m", "server.cli", "serve", "--db", url, "--port", "0", "--no-viewer",
                        "--data", str(tmp_path / "data")], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert f"lab:***@127.0.0.1:{port}/tankside" in lines[0] and "s3cret" not in r.stderr
    assert "Traceback" not in r.stderr
