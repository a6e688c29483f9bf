"""Several tanks on one service: the ``tank`` table and the tank of each trial.

- ``tank``: one row per tank (server/tank/models.py): name, kind (sim | sim-manual | real), tracking
  (truth | camera), camera, corners, robot address, background, simulation speed, description and
  configuration overrides (JSON).
- ``trial.tank``: the tank that runs or ran the trial (existing trials: ``default``, the tank of
  ``tankside serve --tank ...``).
- ``uq_trial_one_running``: one running trial per tank (was: one in all). Downgrade fails while two
  tanks have a trial running.

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0006"
down_revision = "0005"
branch_labels = None
depends_on = None

RUNNING_SQL = "status = 'running'"


def _str(n: int):
    return sqlmodel.AutoString(length=n)


def upgrade() -> None:
    op.create_table(
        "tank",
        sa.Column("name", _str(64), nullable=False),
        sa.Column("kind", _str(16), nullable=False),
        sa.Column("tracking", _str(16), nullable=False),
        sa.Column("camera", _str(500), nullable=True),
        sa.Column("corners", _str(200), nullable=True),
        sa.Column("robot_udp", _str(300), nullable=True),
        sa.Column("background", _str(500), nullable=True),
        sa.Column("sim_speed", sa.Float(), nullable=True),
        sa.Column("description", _str(500), nullable=True),
        sa.Column("config", sa.JSON(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("name"),
    )
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("tank", _str(64), nullable=False, server_default="default"))
    op.drop_index("uq_trial_one_running", table_name="trial")
    op.create_index("uq_trial_one_running", "trial", ["tank"], unique=True,
                    sqlite_where=sa.text(RUNNING_SQL), postgresql_where=sa.text(RUNNING_SQL))


def downgrade() -> None:
    op.drop_index("uq_trial_one_running", table_name="trial")
    op.create_index("uq_trial_one_running", "trial", ["status"], unique=True,
                    sqlite_where=sa.text(RUNNING_SQL), postgresql_where=sa.text(RUNNING_SQL))
    with op.batch_alter_table("trial") as batch:
        batch.drop_column("tank")
    op.drop_table("tank")
