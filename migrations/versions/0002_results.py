"""Pre-trials and the values a trial used: experiment kind and reference experiment; trial fixed value and
reference distribution.

- ``experiment.kind``: "experiment" (competent against a control mode) or "pretrial" (competent only; its
  finished trials give the reference carefulness distribution and its mean).
- ``experiment.reference_experiment_id``: the pre-trial experiment whose distribution and mean this
  experiment's control trials use instead of the configured defaults.
- ``experiment.control_mode`` becomes nullable (a pre-trial experiment has none).
- ``trial.fixed_value`` and ``trial.reference_distribution``: the fixed carefulness and the 10-bin
  reference distribution the trial ran with.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0002"
down_revision = "0001"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("experiment") as batch:
        batch.add_column(sa.Column("kind", sqlmodel.AutoString(length=16), nullable=False,
                                   server_default="experiment"))
        batch.add_column(sa.Column("reference_experiment_id", sa.Integer(), nullable=True))
        batch.alter_column("control_mode", existing_type=sqlmodel.AutoString(length=16), nullable=True)
        batch.create_foreign_key("fk_experiment_reference_experiment_id", "experiment",
                                 ["reference_experiment_id"], ["id"])
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("fixed_value", sa.Float(), nullable=True))
        batch.add_column(sa.Column("reference_distribution", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trial") as batch:
        batch.drop_column("reference_distribution")
        batch.drop_column("fixed_value")
    op.execute("UPDATE experiment SET control_mode = 'fixed' WHERE control_mode IS NULL")
    with op.batch_alter_table("experiment") as batch:
        batch.drop_constraint("fk_experiment_reference_experiment_id", type_="foreignkey")
        batch.alter_column("control_mode", existing_type=sqlmodel.AutoString(length=16), nullable=False)
        batch.drop_column("reference_experiment_id")
        batch.drop_column("kind")
