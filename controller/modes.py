"""The robot's modes (docs/method.md §4): how its carefulness is set. Defined here once; the behaviour,
the control loop, the service's schemas and the panel (GET /api/meta) take them from here."""

from __future__ import annotations

from enum import StrEnum


class Mode(StrEnum):
    COMPETENT = "competent"  # carefulness follows the fish's avoidance score
    FIXED = "fixed"  # one carefulness for every approach phase
    RANDOM = "random"  # a carefulness drawn per approach phase
    INVERSE = "inverse"  # the competent rule with the opposite sign


MODES: tuple[str, ...] = tuple(m.value for m in Mode)
# The modes an experiment compares with the competent one.
CONTROL_MODES: tuple[str, ...] = tuple(m.value for m in Mode if m is not Mode.COMPETENT)
