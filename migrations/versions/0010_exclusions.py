"""Records a lab can publish: a trial the experimenter leaves out of the results, with the reason.

- ``trial.excluded``: the experimenter excluded the trial (``PATCH /api/trials/{id}`` with
  ``{"excluded": true, "excluded_reason": "..."}``); it is left out of results, figures, CSV and report
  and listed under ``left_out`` with the reason. Existing trials: false.
- ``trial.excluded_reason``: the experimenter's reason (null while included).

Typed session fields need no column: ``experiment.session_fields`` (JSON) holds either names (the old
form, text fields) or ``{name, kind, unit}`` objects.

Revision ID: 0010
Revises: 0009
Create Date: 2026-12-22
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0010"
down_revision = "0009"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("trial") as batch:
        batch.add_column(sa.Column("excluded", sa.Boolean(), nullable=False, server_default=sa.false()))
        batch.add_column(sa.Column("excluded_reason", sqlmodel.AutoString(length=500), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("trial") as batch:
        batch.drop_column("excluded_reason")
        batch.drop_column("excluded")
