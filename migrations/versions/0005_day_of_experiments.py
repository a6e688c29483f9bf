"""A day at the tank: the queue's order, session fields and run parameters per trial, archived
experiments, and a fish freed by every aborted trial.

- ``trial.queue_rank``: the order of the queued trials (null: in the order they were queued, ``id``);
  moving a trial in the queue renumbers the queued trials' ranks.
- ``trial.session``: the experimenter's session fields of the trial (experimenter, water temperature ...),
  a JSON object of text values.
- ``trial.run_parameters``: what the trial ran with (tank, simulation speed, software version, the
  controller configuration), stored when it starts.
- ``experiment.archived``: an experiment set aside (its trials and results stay).
- ``experiment.session_fields``: the names of the session fields its trials record (null: the defaults).
- ``uq_trial_fish_held``: an aborted trial no longer holds its fish, also one that had started (an aborted
  trial does not count, so its fish can be queued again). Downgrade fails if a fish has been re-queued
  after an aborted trial that had started (the old rule would forbid it).

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0005"
down_revision = "0004"
branch_labels = None
depends_on = None

OLD_HOLDS_FISH_SQL = "NOT (status = 'aborted' AND started_at IS NULL)"
NEW_HOLDS_FISH_SQL = "status != 'aborted'"


def _held_index(where: str) -> None:
    op.create_index("uq_trial_fish_held", "trial", ["fish_id"], unique=True,
                    sqlite_where=sa.text(where), postgresql_where=sa.text(where))


def upgrade() -> None:
    with op.batch_alter_table("experiment") as batch:
        batch.add_column(sa.Column("archived", sa.Boolean(), nullable=False, server_default=sa.false()))
        batch.add_column(sa.Column("session_fields", sa.JSON(), nullable=True))
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("queue_rank", sa.Integer(), nullable=True))
        batch.add_column(sa.Column("session", sa.JSON(), nullable=True))
        batch.add_column(sa.Column("run_parameters", sa.JSON(), nullable=True))
    op.drop_index("uq_trial_fish_held", table_name="trial")
    _held_index(NEW_HOLDS_FISH_SQL)


def downgrade() -> None:
    op.drop_index("uq_trial_fish_held", table_name="trial")
    _held_index(OLD_HOLDS_FISH_SQL)
    with op.batch_alter_table("trial") as batch:
        batch.drop_column("run_parameters")
        batch.drop_column("session")
        batch.drop_column("queue_rank")
    with op.batch_alter_table("experiment") as batch:
        batch.drop_column("session_fields")
        batch.drop_column("archived")
