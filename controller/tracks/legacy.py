"""Events written before they had typed fields: what their text meant, read once at the border.

Track files and database rows from before the typed fields (``stage``, ``end_reason``, ``prompt_kind``;
controller/trial_log.py: Event) said these things in the text only: a stage event's text began with the
stage's name (``"trial: the fish left ..."``, ``"ended (stopped): ..."``), a prompt or ack event's text was
the prompt's kind (since migration 0004). :func:`typed_fields` recovers them; it is called only where old
data come in: reading a track file whose events have no typed columns (controller/tracks/reading.py) and
the database migration 0008 that fills the new columns of the stored events. Nothing else reads text.
"""

from __future__ import annotations

from controller.experimenter import PROMPTS
from controller.trial_log import STAGE_NAMES, EndReason

_END_REASONS = {r.value for r in EndReason}


def typed_fields(type_: str, text: str) -> dict:
    """``{"stage", "end_reason", "prompt_kind"}`` of an old event (None where the text does not say)."""
    out: dict = {"stage": None, "end_reason": None, "prompt_kind": None}
    text = text or ""
    if type_ == "stage":
        head = text.split(":", 1)[0].strip()
        name = head.split(" ", 1)[0].split("(", 1)[0]
        if name in STAGE_NAMES:
            out["stage"] = name
        if name == "ended" and head.startswith("ended (") and ")" in head:
            reason = head[len("ended ("):].split(")", 1)[0]
            if reason in _END_REASONS:
                out["end_reason"] = reason
    elif type_ in ("prompt", "ack"):
        kind = text.split(":", 1)[0].strip()
        if kind in PROMPTS:
            out["prompt_kind"] = kind
    return out
