"""Prompt events name their prompt: the text of a ``prompt`` event becomes the prompt's kind.

Since the controller records a prompt's kind as the event's text (as it always did for ``ack`` events),
older rows written as ``"door_opened: Open the door of the start box"`` become ``"door_opened"``, so
that every trial lists its prompts the same way. Downgrade writes the old form back.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-15
"""

from __future__ import annotations

import sqlalchemy as sa
from alembic import op

revision = "0004"
down_revision = "0003"
branch_labels = None
depends_on = None

_events = sa.table("trial_event", sa.column("id", sa.Integer), sa.column("type", sa.String),
                   sa.column("text", sa.String))


def _rewrite(new_text) -> None:
    conn = op.get_bind()
    rows = conn.execute(sa.select(_events.c.id, _events.c.text).where(_events.c.type == "prompt")).all()
    for row_id, text in rows:
        changed = new_text(text)
        if changed != text:
            conn.execute(_events.update().where(_events.c.id == row_id).values(text=changed))


def upgrade() -> None:
    from controller.experimenter import PROMPTS

    def kind_of(text: str) -> str:
        kind = text.split(":", 1)[0].strip()
        return kind if kind in PROMPTS else text

    _rewrite(kind_of)


def downgrade() -> None:
    from controller.experimenter import PROMPTS

    _rewrite(lambda text: f"{text}: {PROMPTS[text]}" if text in PROMPTS else text)
