"""Dependencies point one way: server uses controller, the controller never imports server (nor by name); what
the commands use outside the service does not import FastAPI."""

from __future__ import annotations

import ast
from pathlib import Path

CONTROLLER = Path(__file__).resolve().parents[2] / "controller"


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


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def import_graph(root: Path, packages=("controller", "server")) -> dict[str, set[str]]:
    """Module -> the modules of ``packages`` it imports (anywhere in the file, also inside functions;
    ``from a import b`` counts as importing a.b when that is a module, else a)."""
    files = {module_name(f, root): f for p in packages for f in sorted((root / p).rglob("*.py"))}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        edges = set()
        for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
            if isinstance(node, ast.Import):
                edges |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(anchor + ([base] if base else []))
                for a in node.names:
                    edges.add(f"{base}.{a.name}" if f"{base}.{a.name}" in files else base)
        graph[name] = {e for e in edges if e in files and e != name}
    return graph


def import_circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The groups of modules that import each other, round about (Tarjan's strongly connected components
    with more than one module)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    circles = []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                circles.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return circles


def test_no_module_of_the_controller_or_the_server_imports_one_that_imports_it_back():
    graph = import_graph(CONTROLLER.parent)
    assert len(graph) > 60 and "controller.cli" in graph and "server.cli" in graph
    assert "controller.commands.options" in graph["controller.commands.simulate"]
    assert import_circles(graph) == []


def test_the_circle_check_finds_a_circle_through_a_function_and_a_relative_import(tmp_path):
    (tmp_path / "controller" / "commands").mkdir(parents=True)
    (tmp_path / "server").mkdir()
    for f, text in {"controller/__init__.py": "", "controller/cli.py": "def register():\n    from controller.commands import run\n",
                    "controller/commands/__init__.py": "", "controller/commands/run.py": "from ..cli import register\n",
                    "controller/config.py": "from controller import cli\n", "server/__init__.py": "import controller.config\n"}.items():
        (tmp_path / f).write_text(text)
    graph = import_graph(tmp_path)
    assert graph["controller.commands.run"] == {"controller.cli"}
    assert import_circles(graph) == [["controller.cli", "controller.commands.run"]]


def test_the_database_models_and_the_tank_leases_do_not_import_fastapi():
    # the `tankside token`, `db` and lease-reading commands use them outside the service: FastAPI's import is
    # about 0.3 s of each command's start (server/errors.py, server/input_rules.py)
    import subprocess
    import sys

    code = ("import sys, server.models, server.access.tokens, server.tank.leases, server.errors, server.input_rules; "
            "print(sorted(m for m in sys.modules if m == 'fastapi' or m.startswith('fastapi.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=CONTROLLER.parent)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
