"""Build step of the wheel: the browser panel goes into the package.

The metadata is in pyproject.toml. A wheel (``python -m build``) gets, besides the Python packages,
``server/static/``: the panel's files from web/ and the browser libraries it loads at /vendor/ (the
runtime packages of web/package-lock.json, from web/node_modules/), so an installed Tankside serves
the whole panel without the checkout. An editable install (``pip install -e .``) serves web/ itself.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.errors import SetupError

WEB = Path(__file__).resolve().parent / "web"
PANEL_PACKAGE_DIR = ("server", "static")  # server/settings.py looks for the panel there


def runtime_node_packages(web: Path) -> list[str]:
    """The npm packages the browser loads: every non-dev package of web/package-lock.json."""
    lock = json.loads((web / "package-lock.json").read_text())
    return sorted(key.removeprefix("node_modules/") for key, entry in lock.get("packages", {}).items()
                  if key.startswith("node_modules/") and not entry.get("dev", False))


def copy_panel(web: Path, target: Path) -> None:
    """web/ (without node_modules) and the runtime packages of web/node_modules/ into ``target``."""
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(web, target, ignore=shutil.ignore_patterns("node_modules", "package.json", "package-lock.json"))
    for package in runtime_node_packages(web):
        source = web / "node_modules" / package
        if not (source / "package.json").is_file():
            raise SetupError(f"{source} is missing: run `npm ci` in web/ (scripts/setup does) before building")
        shutil.copytree(source, target / "node_modules" / package, ignore=shutil.ignore_patterns("node_modules"))


class build_py_with_panel(build_py):
    def run(self) -> None:
        super().run()
        if not self.editable_mode and (WEB / "index.html").is_file():
            copy_panel(WEB, Path(self.build_lib).joinpath(*PANEL_PACKAGE_DIR))


setup(cmdclass={"build_py": build_py_with_panel})
