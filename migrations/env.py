"""Alembic environment: runs the migrations on the connection handed over by server.db, or on the URL
given with ``-x url=...`` / ``sqlalchemy.url`` when the alembic tool is used by hand."""

from __future__ import annotations

from alembic import context

from server.access import tokens  # noqa: F401  (its tables api_token, audit_entry join the metadata)
from server.models import SQLModel  # noqa: F401  (the tables' metadata, for autogenerate)
from server.tank import models as tank_models  # noqa: F401  (its table tank joins the metadata)
from server.tank import leases  # noqa: F401  (its tables tank_lease, tank_command)

config = context.config
target_metadata = SQLModel.metadata


def _url() -> str:
    url = context.get_x_argument(as_dictionary=True).get("url") or config.get_main_option("sqlalchemy.url")
    if not url:
        raise RuntimeError("no database URL: pass -x url=sqlite:///file.sqlite")
    return url


def _configure(connection) -> None:
    context.configure(
        connection=connection,
        target_metadata=target_metadata,
        render_as_batch=connection.dialect.name == "sqlite",  # SQLite changes tables by copying them
        compare_type=True,
    )


def run_offline() -> None:
    context.configure(url=_url(), target_metadata=target_metadata, literal_binds=True)
    with context.begin_transaction():
        context.run_migrations()


def run_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _configure(connection)
        with context.begin_transaction():
            context.run_migrations()
        return
    from server.db import check_foreign_keys, foreign_keys_off, make_engine

    engine = make_engine(_url())
    try:
        with engine.connect() as conn:
            sqlite = conn.dialect.name == "sqlite"
            if sqlite:  # a table copied by batch mode must not take its ON DELETE CASCADE children with it
                foreign_keys_off(conn)
            _configure(conn)
            with context.begin_transaction():
                context.run_migrations()
                if sqlite:
                    check_foreign_keys(conn)
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_offline()
else:
    run_online()
