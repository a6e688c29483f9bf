"""A queue per tank: ``trial.queued_tank``, the tank a queued trial waits for.

- ``trial.queued_tank``: the tank the trial was queued to (``POST /api/experiments/{id}/trials`` with
  ``{"tank": NAME}``); NULL: any tank (it starts on the tank named at its start, else the default tank).
  Existing trials: NULL. ``trial.tank`` stays the tank that runs or ran it.

Revision ID: 0007
Revises: 0006
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0007"
down_revision = "0006"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("queued_tank", sqlmodel.AutoString(length=64), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trial") as batch:
        batch.drop_column("queued_tank")
