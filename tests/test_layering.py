"""Dependencies point one way: server uses controller, the controller never imports server (nor by name)."""

from __future__ import annotations

import ast
from pathlib import Path

CONTROLLER = Path(__file__).resolve().parents[1] / "controller"


def imported_names(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.append(node.module)
        elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) in (
                "import_module", "__import__"):
            names += [a.value for a in node.args if isinstance(a, ast.Constant) and isinstance(a.value, str)]
    return names


def test_the_controller_never_imports_the_server():
    files = sorted(CONTROLLER.rglob("*.py"))
    assert len(files) > 20
    bad = [f"{f.relative_to(CONTROLLER.parent)}: {n}" for f in files for n in imported_names(f)
           if n == "server" or n.startswith("server.")]
    assert bad == []


def test_the_check_sees_an_import_by_name(tmp_path):
    f = tmp_path / "m.py"
    f.write_text("import importlib\nimportlib.import_module('server.commands')\nfrom server import db\n")
    assert sorted(imported_names(f)) == ["importlib", "server", "server.commands"]
