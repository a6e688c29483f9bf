"""The base of every configuration section (controller.config): frozen, unknown keys refused.

A typo in a TOML file is then reported with the key's full dotted name, and defaults are validated too.
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)
