"""Typed session fields (docs/api.md "Session fields"): a field is text, or a number with a unit (e.g. the
water temperature in °C). A number field takes a JSON number or a text with a decimal point or comma
("26,5" is stored as 26.5); anything else is refused with a message that says what to type."""

from __future__ import annotations

import math
import re

from fastapi import HTTPException

SESSION_FIELD_KINDS = ("text", "number")
DEFAULT_SESSION_FIELDS = (
    {"name": "experimenter", "kind": "text", "unit": None},
    {"name": "water temperature", "kind": "number", "unit": "°C"},
)
_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)$")


def field_type(item) -> dict:
    """A stored session field as ``{name, kind, unit}`` (an older experiment stores names: text fields)."""
    if isinstance(item, str):
        return {"name": item, "kind": "text", "unit": None}
    return {"name": item["name"], "kind": item.get("kind", "text"), "unit": item.get("unit") or None}


def parse_number(text: str) -> float | None:
    """A number typed by hand: decimal point or comma, no thousands separators (None: not a number)."""
    t = text.strip().replace(" ", "")
    if not _NUMBER.match(t):
        return None
    v = float(t.replace(",", "."))
    return v if math.isfinite(v) else None


def session_value(name: str, field: dict | None, value) -> str | float:
    """The value stored for a session field: text stripped, or a number for a number field."""
    if field is None or field["kind"] == "text":
        return str(value).strip() if not isinstance(value, str) else value.strip()
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = float(value)
    else:
        v = parse_number(str(value))
    if v is None or not math.isfinite(v):
        unit = f" in {field['unit']}" if field.get("unit") else ""
        raise HTTPException(422, f"session: {name!r} is a number{unit}: type e.g. 26.5 or 26,5, not {value!r}")
    return v


def session_field_types(exp) -> list[dict]:
    """The session fields an experiment's trials record, as {name, kind, unit} (its own list, or the defaults)."""
    if exp is not None and exp.session_fields:
        return [field_type(f) for f in exp.session_fields]
    return [dict(f) for f in DEFAULT_SESSION_FIELDS]
