"""Schemathesis hooks for tests/server/test_api_schema.py (loaded through SCHEMATHESIS_HOOKS).

A fish's arrival may not be in the future (a rule relative to today, which a static schema cannot
state): generated bodies with a later ``arrived_on`` are left out rather than reported as valid
requests the service refused.
"""

from __future__ import annotations

import datetime

import schemathesis


@schemathesis.hook
def filter_body(ctx, body) -> bool:
    if isinstance(body, dict) and isinstance(body.get("arrived_on"), str):
        try:
            return datetime.date.fromisoformat(body["arrived_on"]) <= datetime.date.today()
        except ValueError:
            return True  # not a date: a schema-invalid body, kept for the negative checks
    return True
