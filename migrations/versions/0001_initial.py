"""The initial schema: fish, body sizes, experiments, trials, trial events.

Revision ID: 0001
Revises:
Create Date: 2026-12-12
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0001"
down_revision = None
branch_labels = None
depends_on = None

# The same conditions as server.models (copied, so that this migration never changes with the models).
TRIAL_HOLDS_FISH_SQL = "NOT (status = 'aborted' AND started_at IS NULL)"
TRIAL_RUNNING_SQL = "status = 'running'"


def _str(n: int) -> sqlmodel.AutoString:
    return sqlmodel.AutoString(length=n)


def upgrade() -> None:
    op.create_table(
        "fish",
        sa.Column("id", sa.Integer(), primary_key=True, nullable=False),
        sa.Column("tag", _str(64), nullable=False),
        sa.Column("holding_tank", _str(64), nullable=True),
        sa.Column("sex", _str(16), nullable=True),
        sa.Column("arrived_on", sa.Date(), nullable=True),
        sa.Column("notes", _str(2000), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_fish_tag", "fish", ["tag"], unique=True)

    op.create_table(
        "body_size",
        sa.Column("id", sa.Integer(), primary_key=True, nullable=False),
        sa.Column("standard_length_mm", sa.Float(), nullable=False),
        sa.Column("fish_id", sa.Integer(), sa.ForeignKey("fish.id", ondelete="CASCADE"), nullable=False),
        sa.Column("measured_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("notes", _str(500), nullable=True),
    )
    op.create_index("ix_body_size_fish_id", "body_size", ["fish_id"])

    op.create_table(
        "experiment",
        sa.Column("id", sa.Integer(), primary_key=True, nullable=False),
        sa.Column("name", _str(120), nullable=False),
        sa.Column("control_mode", _str(16), nullable=False),
        sa.Column("trial_duration_s", sa.Float(), nullable=False),
        sa.Column("first_mode", _str(16), nullable=False),
        sa.Column("description", _str(2000), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_experiment_name", "experiment", ["name"], unique=True)

    op.create_table(
        "trial",
        sa.Column("id", sa.Integer(), primary_key=True, nullable=False),
        sa.Column("experiment_id", sa.Integer(), sa.ForeignKey("experiment.id"), nullable=False),
        sa.Column("fish_id", sa.Integer(), sa.ForeignKey("fish.id"), nullable=False),
        sa.Column("mode", _str(16), nullable=False),
        sa.Column("status", _str(16), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("ended_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("end_reason", _str(500), nullable=True),
        sa.Column("track_file", _str(500), nullable=True),
        sa.Column("summary", sa.JSON(), nullable=True),
    )
    op.create_index("ix_trial_experiment_id", "trial", ["experiment_id"])
    op.create_index("ix_trial_fish_id", "trial", ["fish_id"])
    op.create_index("ix_trial_status", "trial", ["status"])
    op.create_index(
        "uq_trial_fish_held", "trial", ["fish_id"], unique=True,
        sqlite_where=sa.text(TRIAL_HOLDS_FISH_SQL), postgresql_where=sa.text(TRIAL_HOLDS_FISH_SQL),
    )
    op.create_index(
        "uq_trial_one_running", "trial", ["status"], unique=True,
        sqlite_where=sa.text(TRIAL_RUNNING_SQL), postgresql_where=sa.text(TRIAL_RUNNING_SQL),
    )

    op.create_table(
        "trial_event",
        sa.Column("id", sa.Integer(), primary_key=True, nullable=False),
        sa.Column("trial_id", sa.Integer(), sa.ForeignKey("trial.id", ondelete="CASCADE"), nullable=False),
        sa.Column("t_s", sa.Float(), nullable=True),
        sa.Column("type", _str(32), nullable=False),
        sa.Column("text", _str(2000), nullable=False),
        sa.Column("source", _str(16), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
    )
    op.create_index("ix_trial_event_trial_id", "trial_event", ["trial_id"])


def downgrade() -> None:
    op.drop_table("trial_event")
    op.drop_table("trial")
    op.drop_table("experiment")
    op.drop_table("body_size")
    op.drop_table("fish")
