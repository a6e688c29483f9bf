"""Events carry typed fields: ``trial_event.stage``, ``end_reason``, ``prompt_kind``.

What a stored event meant was in its text only; programs now read fields (controller/trial_log.py: Event):

- ``stage``: stage events, the stage entered (acclimatisation, emergence, trial, ended);
- ``end_reason``: the event that ends the trial, why (completed, stopped, aborted, failed);
- ``prompt_kind``: prompt and ack events, the prompt's kind (door_opened, lid_removed, box_removed).

Upgrade adds the columns (NULL where they do not apply) and fills them for the stored events from their
text, once, here (controller/tracks/legacy.py: typed_fields, the same reading old track files get):
``"ended (stopped): ..."`` -> stage ``ended``, end_reason ``stopped``; ``"trial: the fish left ..."`` ->
stage ``trial``; a prompt or ack event whose text is ``door_opened`` -> prompt_kind ``door_opened``. The
texts stay as they were. Downgrade drops the columns (the texts still say it all).

Revision ID: 0008
Revises: 0007
Create Date: 2026-12-16
"""

from __future__ import annotations

import sqlalchemy as sa
import sqlmodel
from alembic import op

revision = "0008"
down_revision = "0007"
branch_labels = None
depends_on = None

_events = sa.table("trial_event", sa.column("id", sa.Integer), sa.column("type", sa.String),
                   sa.column("text", sa.String), sa.column("stage", sa.String),
                   sa.column("end_reason", sa.String), sa.column("prompt_kind", sa.String))


def upgrade() -> None:
    from controller.tracks.legacy import typed_fields

    with op.batch_alter_table("trial_event") as batch:
        batch.add_column(sa.Column("stage", sqlmodel.AutoString(length=32), nullable=True))
        batch.add_column(sa.Column("end_reason", sqlmodel.AutoString(length=16), nullable=True))
        batch.add_column(sa.Column("prompt_kind", sqlmodel.AutoString(length=32), nullable=True))
    conn = op.get_bind()
    rows = conn.execute(sa.select(_events.c.id, _events.c.type, _events.c.text)
                        .where(_events.c.type.in_(("stage", "prompt", "ack")))).all()
    for row_id, type_, text in rows:
        fields = typed_fields(type_, text or "")
        if any(v is not None for v in fields.values()):
            conn.execute(_events.update().where(_events.c.id == row_id).values(**fields))


def downgrade() -> None:
    with op.batch_alter_table("trial_event") as batch:
        batch.drop_column("prompt_kind")
        batch.drop_column("end_reason")
        batch.drop_column("stage")
