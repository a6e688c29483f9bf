"""One driver per tank across services, and stops sent through another service.

- ``tank_lease``: one row per tank that a service drives now: ``holder`` (the service: host, pid, port
  and a random part), ``heartbeat_s`` (seconds since the epoch, renewed every second while held).
  A service takes it before it starts a trial on the tank and gives it back when the trial's end is
  stored; a lease whose heartbeat is older than its expiry (or whose holder is a dead process on the
  same host) is free (server/tank/leases.py).
- ``tank_command``: an emergency stop, stop or abort sent to a service that does not drive the tank; the
  service that holds the tank's lease takes it (``taken_by``), carries it out and stores ``result`` or
  ``error`` with ``done_s``.

Revision ID: 0009
Revises: 0008
Create Date: 2026-12-22
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0009"
down_revision = "0008"
branch_labels = None
depends_on = None


def _str(n: int):
    return sqlmodel.AutoString(length=n)


def upgrade() -> None:
    op.create_table(
        "tank_lease",
        sa.Column("tank", _str(64), nullable=False),
        sa.Column("holder", _str(200), nullable=True),
        sa.Column("heartbeat_s", sa.Float(), nullable=False),
        sa.PrimaryKeyConstraint("tank"),
    )
    op.create_table(
        "tank_command",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("tank", _str(64), nullable=False),
        sa.Column("trial_id", sa.Integer(), nullable=True),
        sa.Column("kind", _str(16), nullable=False),
        sa.Column("sent_by", _str(200), nullable=False),
        sa.Column("holder", _str(200), nullable=False),
        sa.Column("created_s", sa.Float(), nullable=False),
        sa.Column("taken_by", _str(200), nullable=True),
        sa.Column("done_s", sa.Float(), nullable=True),
        sa.Column("result", sa.JSON(), nullable=True),
        sa.Column("error", _str(1000), nullable=True),
        sa.Column("status_code", sa.Integer(), nullable=True),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index("ix_tank_command_open", "tank_command", ["holder", "done_s"])


def downgrade() -> None:
    op.drop_index("ix_tank_command_open", table_name="tank_command")
    op.drop_table("tank_command")
    op.drop_table("tank_lease")
