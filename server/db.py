"""The database: engine (SQLite with WAL and foreign keys, or any SQLAlchemy URL), sessions, migrations.

The schema is created and changed only by the Alembic migrations in ``migrations/`` (applied at start
and by ``tankside db upgrade``); production code never calls ``create_all``.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

from sqlalchemy import event
from sqlalchemy.engine import Engine, make_url
from sqlmodel import Session, create_engine

import migrations

MIGRATIONS_DIR = Path(migrations.__file__).resolve().parent


def is_sqlite(url: str) -> bool:
    return make_url(url).get_backend_name() == "sqlite"


def make_engine(url: str, timeout_s: float = 10.0) -> Engine:
    """An engine for ``url``. SQLite: WAL journal, foreign keys on, waits up to ``timeout_s`` for a lock."""
    if is_sqlite(url):
        db_path = make_url(url).database
        if db_path and db_path != ":memory:":
            Path(db_path).parent.mkdir(parents=True, exist_ok=True)
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": timeout_s})
        event.listen(engine, "connect", _sqlite_on_connect)
        return engine
    return create_engine(url, pool_pre_ping=True)


def _sqlite_on_connect(dbapi_connection, _record) -> None:
    cur = dbapi_connection.cursor()
    cur.execute("PRAGMA journal_mode=WAL")
    cur.execute("PRAGMA foreign_keys=ON")
    cur.execute("PRAGMA synchronous=NORMAL")
    cur.close()


def alembic_config(url: str):
    """Alembic's configuration built in code, so migrations run from any directory and after install."""
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS_DIR))
    cfg.set_main_option("sqlalchemy.url", url.replace("%", "%%"))
    return cfg


def upgrade(url: str, revision: str = "head") -> None:
    """Apply the migrations up to ``revision`` (creates the SQLite file if needed)."""
    _migrate(url, "upgrade", revision)


def downgrade(url: str, revision: str) -> None:
    _migrate(url, "downgrade", revision)


MIGRATION_LOCK_ID = 0x7A4B51DE  # PostgreSQL advisory lock held while migrating (any constant of ours)


def _migrate(url: str, action: str, revision: str) -> None:
    """Run Alembic's ``upgrade`` or ``downgrade`` on an engine of ours (WAL, foreign keys) in one transaction."""
    from alembic import command

    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            if conn.dialect.name == "sqlite":
                foreign_keys_off(conn)
            with conn.begin():
                if conn.dialect.name == "postgresql":  # services starting together migrate one after the other
                    conn.exec_driver_sql(f"SELECT pg_advisory_xact_lock({MIGRATION_LOCK_ID})")
                cfg = alembic_config(url)
                cfg.attributes["connection"] = conn
                getattr(command, action)(cfg, revision)
                if conn.dialect.name == "sqlite":
                    check_foreign_keys(conn)
    finally:
        engine.dispose()


def foreign_keys_off(conn) -> None:
    """SQLite changes a table by copying it and dropping the old one (Alembic's batch mode); with foreign
    keys on, dropping ``trial`` deletes every ``trial_event`` (ON DELETE CASCADE). So migrations run with
    foreign keys off (the pragma only takes effect outside a transaction), and are checked after."""
    conn.exec_driver_sql("PRAGMA foreign_keys=OFF")
    conn.commit()
    if conn.exec_driver_sql("PRAGMA foreign_keys").scalar() != 0:
        raise RuntimeError("cannot migrate the SQLite database: foreign keys could not be switched off")
    conn.commit()


def check_foreign_keys(conn) -> None:
    bad = conn.exec_driver_sql("PRAGMA foreign_key_check").all()
    if bad:
        raise RuntimeError(f"the migration left {len(bad)} rows whose foreign key points nowhere "
                           f"(first: table {bad[0][0]}, row {bad[0][1]}, parent {bad[0][2]})")


def check_reachable(url: str, timeout_s: float = 5.0) -> None:
    """Connect once to a server database (PostgreSQL ...) and give up after ``timeout_s``; raises
    ConnectionError with one line naming the URL without its password. SQLite files are not checked."""
    if is_sqlite(url):
        return
    from sqlalchemy import create_engine as sa_engine

    safe = make_url(url).render_as_string(hide_password=True)
    args = {"connect_timeout": max(1, int(timeout_s))} if make_url(url).get_backend_name() == "postgresql" else {}
    try:
        engine = sa_engine(url, connect_args=args)
    except Exception as err:  # noqa: BLE001 - no driver for the URL, a malformed URL
        raise ConnectionError(f"cannot use the database {safe}: {str(err).splitlines()[0]}") from None
    try:
        with engine.connect():
            pass
    except Exception as err:  # noqa: BLE001 - refused, unknown host, authentication, no such database
        why = str(getattr(err, "orig", None) or err).strip().splitlines()
        raise ConnectionError(f"cannot reach the database {safe}: {why[0] if why else type(err).__name__}") from None
    finally:
        engine.dispose()


def current_revision(url: str) -> str | None:
    from alembic.runtime.migration import MigrationContext

    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            return MigrationContext.configure(conn).get_current_revision()
    finally:
        engine.dispose()


class DataVersion:
    """A counter bumped by every commit of this process's sessions: GET responses and views computed at
    one version stay valid until the next commit (all writes go through this process)."""

    def __init__(self) -> None:
        self.value = 0

    def bump(self, session=None, *_args) -> None:
        if session is not None and session.info.get(BOOKKEEPING):
            return  # (the leases' heartbeat: no answer of the cache shows it)
        self.value += 1


BOOKKEEPING = "tankside_bookkeeping"  # Session(engine, info={BOOKKEEPING: True}): its commits change no data shown


data_version = DataVersion()
event.listen(Session, "after_commit", data_version.bump)


def session_factory(engine: Engine):
    def get_session() -> Iterator[Session]:
        with Session(engine) as session:
            yield session

    return get_session
