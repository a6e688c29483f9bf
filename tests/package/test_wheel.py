"""The wheel works outside the checkout: `python -m build`, a fresh virtual environment with only the
wheel installed (its dependencies resolved from the package index, by uv where the project's set-up put
it in the venv, else by pip), `tankside serve` from there in a folder of its own, every file the panel
loads answers 200, and one short trial runs through the REST API.

Slow (about a minute with uv, two with pip): it runs only with ``--wheel``; scripts/test runs it first, on
one worker, beside the rest of the suite.
"""

from __future__ import annotations

import html.parser
import os
import re
import subprocess
import sys
import time
import zipfile
from pathlib import Path
from urllib.parse import urljoin, urlparse

import httpx
import pytest

from tests.support import http
from tests.support.server_process import fast_config, free_port, wait_for

pytestmark = pytest.mark.integration  # builds the wheel and starts its service

ROOT = Path(__file__).resolve().parents[2]
STARTUP_TIMEOUT_S = 60.0

# import "x"; import ... from "x"; export ... from "x"; import("x")
JS_IMPORT = re.compile(r"""(?:\bimport\s*(?:[\w*{}\s,]+\s*from\s*)?|\bexport\s+[\w*{}\s,]+\s*from\s*|\bimport\s*\(\s*)["']([^"']+)["']""")
CSS_URL = re.compile(r"""url\(\s*["']?([^"')]+)["']?\s*\)|@import\s+["']([^"']+)["']""")


class _Links(html.parser.HTMLParser):
    def __init__(self) -> None:
        super().__init__()
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "script" and a.get("src"):
            self.links.append(a["src"])
        elif tag == "link" and a.get("href") and a.get("rel") in ("stylesheet", "icon", "modulepreload", "manifest"):
            self.links.append(a["href"])
        elif tag == "img" and a.get("src"):
            self.links.append(a["src"])


def references(url: str, content_type: str, text: str) -> list[str]:
    """The same-origin URLs a page, a module or a style sheet loads."""
    if "html" in content_type:
        p = _Links()
        p.feed(text)
        found = p.links
    elif "javascript" in content_type:
        found = JS_IMPORT.findall(text)
    elif "css" in content_type:
        found = [a or b for a, b in CSS_URL.findall(text)]
    else:
        found = []
    out = []
    for ref in found:
        if ref.startswith("data:"):
            continue
        full = urljoin(url, ref)
        if urlparse(full).netloc == urlparse(url).netloc:
            out.append(full.split("#")[0])
    return out


def crawl_panel(base: str) -> dict[str, int]:
    """Every asset reachable from / through HTML, JS imports and CSS, with its status code."""
    seen: dict[str, int] = {}
    todo = [base + "/"]
    while todo:
        url = todo.pop()
        if url in seen:
            continue
        r = http.get(url, timeout=10)
        seen[url] = r.status_code
        if r.status_code == 200:
            todo += references(url, r.headers.get("content-type", ""), r.text)
    return seen


def test_the_crawler_finds_imports_and_styles():
    js = 'import { a } from "./a.js";\nimport "./side.js";\nexport * from "../b.js";\nconst m = import("/vendor/x/y.js");'
    assert references("http://h/pages/p.js", "text/javascript", js) == [
        "http://h/pages/a.js", "http://h/pages/side.js", "http://h/b.js", "http://h/vendor/x/y.js"]
    page = '<link rel="stylesheet" href="/style.css"><script type="module" src="app.js"></script>'
    assert references("http://h/", "text/html", page) == ["http://h/style.css", "http://h/app.js"]
    assert references("http://h/s.css", "text/css", "a { background: url('i.png') } b { c: url(data:x) }") == ["http://h/i.png"]
    assert references("http://h/", "text/html", '<script src="https://cdn.example/x.js"></script>') == []


def clean_env() -> dict[str, str]:
    drop = ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV", "PYTHONSTARTUP")
    return {k: v for k, v in os.environ.items() if k not in drop and not k.startswith("TANKSIDE_")}


def run(cmd: list, cwd: Path, what: str, timeout_s: float = 600) -> subprocess.CompletedProcess:
    t0 = time.monotonic()
    r = subprocess.run([str(c) for c in cmd], cwd=cwd, env=clean_env(), capture_output=True, text=True,
                       timeout=timeout_s)
    print(f"{what}: {time.monotonic() - t0:.1f} s")
    assert r.returncode == 0, f"{what} failed ({r.returncode}):\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    """A fresh virtual environment (outside the checkout) with the wheel built from the checkout."""
    tmp = tmp_path_factory.mktemp("wheel")
    dist = tmp / "dist"
    uv = Path(sys.executable).parent / "uv"  # scripts/setup installs with uv: the same metadata, about 8x faster
    installer = ["--installer", "uv"] if uv.exists() else []
    run([sys.executable, "-m", "build", *installer, "--outdir", dist, ROOT], tmp, "python -m build")
    (wheel,) = dist.glob("tankside-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("server/static/index.html", "server/static/node_modules/uplot/dist/uPlot.esm.js",
                   "migrations/alembic.ini", "migrations/versions/0001_initial.py"):
        assert needed in names, f"{needed} is not in {wheel.name}"
    venv = tmp / "venv"
    if uv.exists():
        run([sys.executable, "-m", "venv", "--without-pip", venv], tmp, "python -m venv")
        # uv, like pip with --no-compile, does not byte-compile the dependencies: the service compiles what
        # it imports
        run([uv, "pip", "install", "-q", "--python", venv / "bin" / "python", wheel], tmp, "uv pip install the wheel")
    else:
        run([sys.executable, "-m", "venv", venv], tmp, "python -m venv")
        # --no-compile: pip would byte-compile every dependency (numpy, scipy, numba ...: about 20 s of CPU)
        run([venv / "bin" / "python", "-m", "pip", "install", "-q", "--no-compile", wheel], tmp,
            "pip install the wheel")
    where = run([venv / "bin" / "python", "-c", "import server.app; print(server.app.__file__)"], tmp, "import").stdout
    assert Path(where.strip()).is_relative_to(venv), f"server imported from {where.strip()}, not the venv"
    return venv


@pytest.fixture(scope="module")
def service(installed, tmp_path_factory):
    """`tankside serve` of the installed wheel, in a folder outside the checkout, on a free port."""
    folder = tmp_path_factory.mktemp("serve")
    port, viewer_port = free_port(), free_port()
    log = (folder / "server.log").open("wb")
    proc = subprocess.Popen(
        [installed / "bin" / "tankside", "serve", "--port", str(port), "--data", "data", "--sim-speed", "100",
         "--config", fast_config(folder), "--viewer-port", str(viewer_port), "--log-level", "warning"],
        cwd=folder, env=clean_env(), stdout=log, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"

    def up():
        if proc.poll() is not None:
            raise AssertionError(f"tankside serve exited with {proc.returncode}:\n{(folder / 'server.log').read_text()}")
        try:
            return http.get(base + "/api/health", timeout=1).status_code == 200
        except httpx.HTTPError:
            return False

    try:
        wait_for(up, STARTUP_TIMEOUT_S, "the installed service to answer", poll_s=0.2)
        yield base, folder, viewer_port
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(10)
        log.close()


@pytest.mark.wheel
@pytest.mark.timeout(900)
def test_the_installed_service_serves_the_whole_panel(service):
    base, folder, viewer_port = service
    statuses = crawl_panel(base)
    missing = {u: s for u, s in statuses.items() if s != 200}
    assert not missing, f"the panel of the installed wheel misses files: {missing}"
    paths = {urlparse(u).path for u in statuses}
    assert {"/", "/app.js", "/style.css", "/vendor/uplot/dist/uPlot.min.css", "/vendor/uplot/dist/uPlot.esm.js"} <= paths
    assert len(paths) >= 10
    assert http.get(f"http://127.0.0.1:{viewer_port}/", timeout=10).status_code == 200  # the 3-D view
    assert not (folder / "web").exists()


@pytest.mark.wheel
@pytest.mark.timeout(900)
def test_a_trial_runs_on_the_installed_service(service):
    base, folder, _ = service
    api = httpx.Client(base_url=base, timeout=10)

    def post(path, body=None):
        r = api.post(path, json=body)
        assert r.status_code in (200, 201), f"POST {path}: {r.status_code} {r.text}"
        return r.json()

    fish = post("/api/fish", {"tag": "W1"})
    exp = post("/api/experiments", {"name": "wheel", "control_mode": "fixed", "trial_duration_s": 10})
    (trial,) = post(f"/api/experiments/{exp['id']}/trials/batch", {"fish_ids": [fish["id"]]})
    assert post(f"/api/trials/{trial['id']}/start")["status"] == "running"

    def ended():
        t = api.get(f"/api/trials/{trial['id']}").json()
        return t if t["status"] not in ("queued", "running") else None

    done = wait_for(ended, 120, "the trial to end", poll_s=0.25)
    assert done["status"] == "completed", done
    assert done["summary"]["duration_s"] == pytest.approx(10.0, abs=0.1)
    track = api.get(f"/api/trials/{trial['id']}/track")
    assert track.status_code == 200 and track.content[:8] == b"\x89HDF\r\n\x1a\n"
    assert (folder / "data" / "tankside.sqlite").is_file()
