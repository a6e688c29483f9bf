"""Rules every request body follows (server/models.py, ``_Input``), in the validation and in the API
document alike:

- numbers are numbers, booleans booleans and dates text: ``"20"`` or ``true`` for a number, ``0`` for
  a boolean or a date is a 422 (a client that sends the wrong JSON type has a bug worth hearing about);
- whole numbers are at most 2^53 - 1 (``MAX_ID``, also the ids' bound in server/ids.py; beyond is a 422, not an
  overflow in the database);
- text holds no control characters (NUL, ESC ...; line breaks and tabs are fine in free text) and no
  bidirectional overrides (U+202A-U+202E, U+2066-U+2069), which make a tag display as another;
- a fish's ``tag`` is letters, digits and `` ._:/#+-`` (it names the fish on labels and in files).
"""

from __future__ import annotations

import re
import types
from datetime import date, datetime
import typing
from typing import Any

# the largest whole number a request may hold: a browser's numbers are exact up to 2^53 - 1 (server/ids.py)
MAX_ID = 2**53 - 1

# free text: \t \n \r allowed; not: control characters, bidirectional marks and overrides, zero-width
# characters and the byte-order mark (they make a text display as another)
_BAD = "\x00-\x08\x0b\x0c\x0e-\x1f\x7f-\x9f\u061c\u200b-\u200f\u2028-\u202e\u2060-\u2069\ufeff"
TEXT_PATTERN = f"^[^{_BAD}]*$"
NONBLANK_PATTERN = f"^[^{_BAD}]*[^\\s{_BAD}][^{_BAD}]*$"  # a field that must not be empty (it is stripped)
TAG_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9 ._:/#+-]*$"
FIELD_PATTERNS = {"tag": TAG_PATTERN}
_text = re.compile(TEXT_PATTERN)
# a session field's name: one line, no path characters ('/', '\\'), not blank at its ends
SESSION_KEY_PATTERN = f"^[^\\s/\\\\{_BAD}]([^\\t\\n\\r/\\\\{_BAD}]*[^\\s/\\\\{_BAD}])?$"
LINE_PATTERN = f"^[^\\t\\n\\r{_BAD}]*$"  # a session value: one line of text
SESSION_KEY = re.compile(SESSION_KEY_PATTERN)
_line = re.compile(LINE_PATTERN)


def _kinds(annotation) -> set[type]:
    """The plain types an annotation admits (int | None -> {int, NoneType}; list[int] -> {list, int})."""
    out: set[type] = set()
    origin = typing.get_origin(annotation)
    if origin is typing.Annotated:
        return _kinds(typing.get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        for a in typing.get_args(annotation):
            out |= _kinds(a)
        return out
    if origin in (list, tuple, set):
        out.add(list)
        for a in typing.get_args(annotation):
            out |= _kinds(a)
        return out
    if origin is typing.Literal:
        return {type(a) for a in typing.get_args(annotation)}
    if isinstance(annotation, type):
        out.add(annotation)
    return out


def check_value(name: str, annotation, value: Any) -> Any:
    """Before pydantic's own validation: refuse what it would coerce (raises ValueError)."""
    kinds = _kinds(annotation)
    numeric = bool(kinds & {int, float}) and bool not in kinds
    boolean = bool in kinds and not kinds & {int, float, str}
    dated = bool(kinds & {date, datetime}) and not kinds & {int, float}
    if name == "session" and isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(k, str) or not SESSION_KEY.match(k):
                raise ValueError(f"session field name {k!r}: one line of text without control characters, "
                                 "'/' or '\\', not blank at its ends")
            if isinstance(v, str) and not _line.match(v):
                raise ValueError(f"session field {k!r}: its value is one line of text (no TAB, line break or "
                                 "control characters)")
    items = value if isinstance(value, list) else [value]
    for v in items:
        if numeric and isinstance(v, (bool, str)):
            raise ValueError(f"give a number, not {type(v).__name__} {v!r}")
        if boolean and v is not None and not isinstance(v, bool):
            raise ValueError(f"give true or false, not {v!r}")
        if dated and isinstance(v, (int, float)):
            raise ValueError(f"give a date as text (YYYY-MM-DD), not the number {v!r}")
        if isinstance(v, int) and not isinstance(v, bool) and abs(v) > MAX_ID:
            raise ValueError(f"{v} is out of range (at most {MAX_ID})")
        if isinstance(v, float) and int in kinds and float not in kinds and not abs(v) <= MAX_ID:
            raise ValueError(f"{v!r} is out of range (a whole number, at most {MAX_ID})")
        if isinstance(v, str):
            pattern = FIELD_PATTERNS.get(name)
            if pattern is not None and not re.match(pattern, v):
                raise ValueError("use letters, digits, spaces and . _ : / # + - (starting with a letter or digit)")
            if not _text.match(v):
                raise ValueError("text may not hold control characters (NUL, ESC ...) or bidirectional overrides")
    return value


def schema_rules(schema: dict, _cls=None) -> None:
    """``json_schema_extra`` of the request bodies: the same rules in the API document."""
    for name, prop in schema.get("properties", {}).items():
        for option in prop.get("anyOf", [prop]):
            _add(name, option)
            if name == "session" and option.get("type") == "object":  # check_value's rule, stated
                option.setdefault("propertyNames", {})["pattern"] = SESSION_KEY_PATTERN
                for value in option.get("additionalProperties", {}).get("anyOf", []):
                    if value.get("type") == "string":
                        value["pattern"] = LINE_PATTERN


def _add(name: str, s: dict) -> None:
    kind = s.get("type")
    if kind == "string" and "enum" not in s and "const" not in s and "format" not in s:
        s.setdefault("pattern", FIELD_PATTERNS.get(name) or (NONBLANK_PATTERN if s.get("minLength", 0) >= 1
                                                              else TEXT_PATTERN))
    elif kind == "integer":
        s.setdefault("maximum", MAX_ID)
        s.setdefault("minimum", -MAX_ID)
    elif kind == "array" and isinstance(s.get("items"), dict):
        for option in s["items"].get("anyOf", [s["items"]]):  # (items of several kinds: each)
            _add(name, option)
