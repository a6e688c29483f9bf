"""One vocabulary: trial statuses and the robot's modes are the enums (controller/statuses.py TrialStatus,
controller/modes.py Mode), never bare strings in controller/ or server/. Checked on the code's syntax
trees: a string constant equal to a status or a mode is allowed only where the enum is defined, as a
dict key or a looked-up key (a JSON field's name, e.g. "running": true, meta.get("stopped")) and inside an f-string (words of a message)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from controller.modes import Mode
from controller.statuses import TrialStatus

ROOT = Path(__file__).resolve().parents[2]
DEFINED_IN = {"controller/statuses.py", "controller/modes.py", "controller/trial_log.py"}


def bare_literals(values: set[str], root: Path = ROOT) -> list[str]:
    out = []
    for folder in ("controller", "server"):
        for path in sorted((root / folder).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            if rel in DEFINED_IN:
                continue
            tree = ast.parse(path.read_text(encoding="utf-8"))
            allowed: set[int] = set()
            for node in ast.walk(tree):
                if isinstance(node, ast.Dict):
                    allowed |= {id(k) for k in node.keys if k is not None}
                elif isinstance(node, ast.JoinedStr):
                    allowed |= {id(n) for n in ast.walk(node)}
                elif isinstance(node, ast.Subscript):  # a JSON field's name: record["stopped"]
                    allowed.add(id(node.slice))
                elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get"
                      and node.args):  # ... or meta.get("stopped")
                    allowed.add(id(node.args[0]))
            for node in ast.walk(tree):
                if (isinstance(node, ast.Constant) and isinstance(node.value, str) and node.value in values
                        and id(node) not in allowed):
                    out.append(f"{rel}:{node.lineno}: {node.value!r}")
    return out


@pytest.mark.parametrize(("enum", "values"), [("TrialStatus", {s.value for s in TrialStatus}),
                                              ("Mode", {m.value for m in Mode})])
def test_no_bare_status_or_mode_literal_outside_its_enum(enum, values):
    found = bare_literals(values)
    assert found == [], f"use {enum} instead of these strings:\n" + "\n".join(found)


def test_the_check_finds_a_bare_literal(tmp_path):
    """The check can fail: a status compared as a string is found."""
    src = 'def f(t):\n    return t.status == "running" and {"running": True} and f"{t} stopped"\n'
    tree = ast.parse(src)
    hits = [n.value for n in ast.walk(tree) if isinstance(n, ast.Constant) and n.value == "running"]
    assert len(hits) == 2  # the comparison and the dict key; the checker allows only the key
    folder = tmp_path / "controller"
    folder.mkdir()
    (folder / "bad.py").write_text(src)
    (tmp_path / "server").mkdir()
    assert bare_literals({"running", "stopped"}, tmp_path) == ["controller/bad.py:2: 'running'"]
