"""The Alembic migrations on a real SQLite file: upgrade gives the models' schema, downgrade removes it,
upgrade again works and keeps data, and `tankside db upgrade` works from any directory."""

from __future__ import annotations

import sqlite3
import subprocess
import sys

from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import inspect

from server import db
from server.models import SQLModel

TABLES = {"fish", "body_size", "experiment", "trial", "trial_event"}


def _head() -> str:
    from alembic.script import ScriptDirectory

    return ScriptDirectory.from_config(db.alembic_config("sqlite://")).get_current_head()


def _url(path) -> str:
    return f"sqlite:///{path}"


def test_upgrade_on_an_empty_file_creates_the_models_schema(tmp_path):
    path = tmp_path / "empty.sqlite"
    db.upgrade(_url(path))
    assert db.current_revision(_url(path)) == _head()
    engine = db.make_engine(_url(path))
    try:
        insp = inspect(engine)
        assert TABLES <= set(insp.get_table_names())
        with engine.connect() as conn:
            # the migration and the SQLModel tables agree (columns, types, indexes, foreign keys)
            diff = compare_metadata(MigrationContext.configure(conn, opts={"compare_type": True}), SQLModel.metadata)
            assert diff == []
            assert conn.exec_driver_sql("PRAGMA journal_mode").scalar() == "wal"
            assert conn.exec_driver_sql("PRAGMA foreign_keys").scalar() == 1
        indexes = {i["name"]: i for i in insp.get_indexes("trial")}
        assert indexes["uq_trial_fish_held"]["unique"] and indexes["uq_trial_one_running"]["unique"]
    finally:
        engine.dispose()


def test_the_partial_unique_indexes_guard_fish_and_running_trials(tmp_path):
    path = tmp_path / "guard.sqlite"
    db.upgrade(_url(path))
    con = sqlite3.connect(path)
    con.execute("PRAGMA foreign_keys=ON")
    con.execute("INSERT INTO fish (id, tag, created_at) VALUES (1, 'A', '2026-01-01'), (2, 'B', '2026-01-01')")
    con.execute("INSERT INTO experiment (id, name, control_mode, trial_duration_s, first_mode, created_at) "
                "VALUES (1, 'e', 'fixed', 600, 'competent', '2026-01-01')")
    ins = ("INSERT INTO trial (experiment_id, fish_id, mode, status, seed, created_at, started_at) "
           "VALUES (1, ?, 'competent', ?, 1, '2026-01-01', ?)")
    con.execute(ins, (1, "aborted", None))  # aborted before it started: frees the fish
    con.execute(ins, (1, "running", "2026-01-01"))  # so the fish can have a trial again
    for args in ((1, "queued", None), (2, "running", "2026-01-01")):  # fish held twice; two running
        try:
            con.execute(ins, args)
        except sqlite3.IntegrityError:
            continue
        raise AssertionError(f"insert {args} should have been refused")
    try:
        con.execute(ins, (99, "queued", None))  # foreign key on
    except sqlite3.IntegrityError:
        pass
    else:
        raise AssertionError("a trial of an unknown fish should be refused")
    con.close()


def test_downgrade_and_upgrade_again(tmp_path):
    url = _url(tmp_path / "dg.sqlite")
    db.upgrade(url)
    db.downgrade(url, "base")
    assert db.current_revision(url) is None
    engine = db.make_engine(url)
    assert not TABLES & set(inspect(engine).get_table_names())
    engine.dispose()
    db.upgrade(url)
    assert db.current_revision(url) == _head()


def test_upgrade_twice_keeps_the_data(tmp_path):
    path = tmp_path / "keep.sqlite"
    db.upgrade(_url(path))
    con = sqlite3.connect(path)
    con.execute("INSERT INTO fish (tag, created_at) VALUES ('kept', '2026-01-01')")
    con.commit()
    con.close()
    db.upgrade(_url(path))
    con = sqlite3.connect(path)
    assert con.execute("SELECT tag FROM fish").fetchall() == [("kept",)]
    con.close()


def test_the_db_upgrade_command_works_from_any_directory(tmp_path):
    elsewhere = tmp_path / "somewhere"
    elsewhere.mkdir()
    data = tmp_path / "data"
    r = subprocess.run([sys.executable, "-m", "server.cli", "db", "upgrade", "--data", str(data)],
                       cwd=elsewhere, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert f"revision {_head()}" in r.stdout
    assert (data / "tankside.sqlite").is_file()
    r = subprocess.run([sys.executable, "-m", "server.cli", "db", "upgrade", "--db", "postgresql://nobody@127.0.0.1:1/x"],
                       cwd=elsewhere, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "cannot migrate" in r.stderr and "Traceback" not in r.stderr


def test_0002_keeps_existing_experiments_as_experiments_and_adds_the_trial_values(tmp_path):
    url = _url(tmp_path / "old.sqlite")
    db.upgrade(url, "0001")
    con = sqlite3.connect(tmp_path / "old.sqlite")
    con.execute("INSERT INTO experiment (id, name, control_mode, trial_duration_s, first_mode, created_at) "
                "VALUES (1, 'e', 'fixed', 600, 'competent', '2026-01-01')")
    con.commit()
    con.close()
    db.upgrade(url, "0002")
    con = sqlite3.connect(tmp_path / "old.sqlite")
    assert con.execute("SELECT kind, control_mode, reference_experiment_id FROM experiment").fetchall() == [
        ("experiment", "fixed", None)]
    con.execute("INSERT INTO experiment (id, name, kind, trial_duration_s, first_mode, created_at) "
                "VALUES (2, 'pre', 'pretrial', 600, 'competent', '2026-01-01')")  # no control mode
    con.commit()
    cols = {r[1] for r in con.execute("PRAGMA table_info(trial)")}
    assert {"fixed_value", "reference_distribution"} <= cols
    con.close()
    db.downgrade(url, "0001")
    con = sqlite3.connect(tmp_path / "old.sqlite")
    assert con.execute("SELECT id, control_mode FROM experiment ORDER BY id").fetchall() == [(1, "fixed"), (2, "fixed")]
    con.close()


def test_0004_prompt_events_keep_their_kind_as_text_and_downgrade_restores_the_words(tmp_path):
    url = _url(tmp_path / "old.sqlite")
    db.upgrade(url, "0003")
    con = sqlite3.connect(tmp_path / "old.sqlite")
    con.execute("INSERT INTO fish (id, tag, created_at) VALUES (1, 'f', '2026-01-01')")
    con.execute("INSERT INTO experiment (id, name, kind, control_mode, trial_duration_s, first_mode, created_at) "
                "VALUES (1, 'e', 'experiment', 'fixed', 600, 'competent', '2026-01-01')")
    con.execute("INSERT INTO trial (id, experiment_id, fish_id, mode, status, seed, created_at) "
                "VALUES (1, 1, 1, 'fixed', 'completed', 7, '2026-01-01')")
    rows = [("prompt", "door_opened: Open the door of the start box"), ("ack", "door_opened"),
            ("note", "lid_removed: the lid stuck"), ("prompt", "something else: kept")]
    for i, (type_, text) in enumerate(rows, start=1):
        con.execute("INSERT INTO trial_event (id, trial_id, t_s, type, text, source, created_at) "
                    "VALUES (?, 1, ?, ?, ?, 'controller', '2026-01-01')", (i, float(i), type_, text))
    con.commit()
    con.close()

    def texts():
        con = sqlite3.connect(tmp_path / "old.sqlite")
        try:
            return [r[0] for r in con.execute("SELECT text FROM trial_event ORDER BY id")]
        finally:
            con.close()

    db.upgrade(url, "0004")
    assert texts() == ["door_opened", "door_opened", "lid_removed: the lid stuck", "something else: kept"]
    db.downgrade(url, "0003")
    assert texts() == [text for _, text in rows]
