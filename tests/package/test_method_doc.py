"""docs/method.md carries the sections the code cites (§1..§11, in order) and the configuration's defaults."""

from __future__ import annotations

import math
import re
from pathlib import Path

from controller.config import TanksideConfig

METHOD = Path(__file__).resolve().parents[2] / "docs" / "method.md"
TITLES = ["Frames, units, clock", "Tank, start box, timeline", "Approach distance, avoidance score, follow score",
          "Carefulness", "Approach phase", "Lead phase", "Robot motion",
          "Follow episodes, per-trial metrics and statistics", "The paper's results", "Track files",
          "Simulated guppy"]


def test_sections_are_numbered_in_order():
    heads = re.findall(r"^## §(\d+) (.+)$", METHOD.read_text(), flags=re.M)
    assert [(int(n), t) for n, t in heads] == list(enumerate(TITLES, start=1))


def _stated_defaults(text: str) -> list[tuple[str, str, str]]:
    """(section, key, value) of every "`key` value" in the paragraphs that name a `[section]`'s defaults."""
    out = []
    for para in re.split(r"\n\s*\n", text):
        for m in re.finditer(r"`\[(\w+)\]`:(.*?)(?=Defaults, `\[|\Z)", para, flags=re.S):
            section, body = m.group(1), m.group(2)
            for key, value in re.findall(r"`(\w+)` (pi/2|\"\w+\"|-?\d+(?:\.\d+)?)", body):
                out.append((section, key, value))
    return out


def test_stated_defaults_are_the_configuration_defaults():
    cfg = TanksideConfig()
    stated = _stated_defaults(METHOD.read_text())
    assert len(stated) >= 60  # every section's list was found
    sections = {s for s, _, _ in stated}
    assert {"tank", "protocol", "metrics", "carefulness", "approach", "lead", "robot", "analysis", "guppy"} <= sections
    for section, key, value in stated:
        actual = getattr(getattr(cfg, section), key)
        if value == "pi/2":
            assert math.isclose(actual, math.pi / 2), (section, key)
        elif value.startswith('"'):
            assert actual == value.strip('"'), (section, key, actual)
        else:
            assert math.isclose(float(actual), float(value), rel_tol=1e-9), (section, key, actual, value)
