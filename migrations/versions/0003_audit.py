"""Named access tokens and the audit log (server/access/tokens.py).

- ``api_token``: a person's token by name; only its SHA-256 is stored; ``revoked_at`` once revoked.
- ``audit_entry``: who (``actor``, a token's name) did what (``action`` on ``resource`` ``resource_id``,
  the request's method, path and status) and when (``at``).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0003"
down_revision = "0002"
branch_labels = None
depends_on = None


def upgrade() -> None:
    op.create_table(
        "api_token",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sqlmodel.AutoString(length=64), nullable=False),
        sa.Column("token_sha256", sqlmodel.AutoString(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
        sa.PrimaryKeyConstraint("id"),
        sa.UniqueConstraint("token_sha256"),
    )
    op.create_index("ix_api_token_name", "api_token", ["name"])
    op.create_table(
        "audit_entry",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("actor", sqlmodel.AutoString(length=64), nullable=False),
        sa.Column("action", sqlmodel.AutoString(length=32), nullable=False),
        sa.Column("resource", sqlmodel.AutoString(length=16), nullable=False),
        sa.Column("resource_id", sa.Integer(), nullable=True),
        sa.Column("method", sqlmodel.AutoString(length=8), nullable=False),
        sa.Column("path", sqlmodel.AutoString(length=500), nullable=False),
        sa.Column("status", sa.Integer(), nullable=False),
        sa.PrimaryKeyConstraint("id"),
    )
    op.create_index("ix_audit_entry_resource", "audit_entry", ["resource", "resource_id"])


def downgrade() -> None:
    op.drop_index("ix_audit_entry_resource", table_name="audit_entry")
    op.drop_table("audit_entry")
    op.drop_index("ix_api_token_name", table_name="api_token")
    op.drop_table("api_token")
