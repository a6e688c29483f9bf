"""Alembic migrations of the Tankside database (applied by ``tankside db upgrade`` and at service start).

The Alembic configuration is built in code (server.db.alembic_config), so the migrations run from any
working directory and from an installed package. ``alembic.ini`` here is only for running the
``alembic`` tool by hand: ``alembic -c migrations/alembic.ini -x url=sqlite:///file.sqlite upgrade head``.
"""
