"""One module per `tankside` sub-command; each defines ``register(subparsers)``."""

from __future__ import annotations

import json
import math
import sys


def finite(o):
    """NaN and infinities become null (recursively), so the output is strict JSON."""
    if isinstance(o, float):
        return o if math.isfinite(o) else None
    if isinstance(o, dict):
        return {k: finite(v) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [finite(v) for v in o]
    return o


def print_json(obj) -> None:
    """One strict JSON document on stdout (numpy scalars as numbers)."""
    json.dump(finite(obj), sys.stdout, allow_nan=False, default=_number)
    sys.stdout.write("\n")


def _number(o):
    try:
        return float(o)
    except (TypeError, ValueError):
        return str(o)
