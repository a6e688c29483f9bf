"""Video as the trial's primary record: a tank's ``record_video`` and ``video`` settings.

- ``tank.record_video``: camera trials on the tank record their video (default true; docs/video.md).
- ``tank.video``: the video settings (JSON: codec, quality, keyframe_s, queue_frames); NULL: the defaults.

A trial's video lives beside its track file; whether it has one is read from the data folder.

Revision ID: 0011
Revises: 0010
Create Date: 2026-12-22
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0011"
down_revision = "0010"
branch_labels = None
depends_on = None


def upgrade() -> None:
    with op.batch_alter_table("tank") as batch:
        batch.add_column(sa.Column("record_video", sa.Boolean(), nullable=False, server_default=sa.true()))
        batch.add_column(sa.Column("video", sa.JSON(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("tank") as batch:
        batch.drop_column("video")
        batch.drop_column("record_video")
