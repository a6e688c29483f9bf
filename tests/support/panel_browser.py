"""Shared by the panel's browser tests (tests/web/: test_day.py, test_replay.py, test_tanks.py, test_results.py, ...): the
service with the 3-D viewer, Debian's headless Chromium through Playwright, and a page that records
JavaScript errors and leaves a screenshot in test-artifacts/ when its test fails.

Importing this module skips the test module when Chromium, the panel's npm packages or Playwright are
missing.
"""

from __future__ import annotations

import contextlib
import re
from pathlib import Path

import pytest

from tests.support import http
from tests.support.server_process import ServerProcess
from tests.support.server_process import wait_for as shared_wait_for

# Debian's Chromium headless shell (package chromium-headless-shell: the same Blink and V8 as the browser, without
# its window system; Playwright's own default for headless runs), the binary itself rather than its /usr/bin
# wrapper script, so that Playwright's end of the browser ends the browser; Debian's full Chromium where the
# shell is missing. The shell used about 37 % less CPU for the same panel tests (renderers 13 s against 22 s,
# the browser process 2 s against 6 s; docs/architecture.md "Tests").
CHROMIUM = next((p for p in ("/usr/lib/chromium/chromium-headless-shell", "/usr/bin/chromium") if Path(p).exists()),
                "/usr/lib/chromium/chromium-headless-shell")
ROOT = Path(__file__).resolve().parents[2]
ARTIFACTS = ROOT / "test-artifacts"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--disable-quic", "--autoplay-policy=no-user-gesture-required"]

if not Path(CHROMIUM).exists():
    pytest.skip(f"Debian's Chromium headless shell is not installed at {CHROMIUM} (scripts/setup --browser installs it)",
                allow_module_level=True)
if not (ROOT / "web" / "node_modules" / "uplot").is_dir():
    pytest.skip("the panel's npm packages are missing: run scripts/setup (npm ci in web/)", allow_module_level=True)

sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (Python) is not installed: pip install -e '.[dev]'")
expect = sync_api.expect


class PanelServer(ServerProcess):
    """The test service (tests/support/server_process.py) with a small JSON API helper; ``viewer``: the 3-D view
    on a free port."""

    def __init__(self, *args, viewer: bool = False, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.viewer = viewer

    def command(self) -> list[str]:
        cmd = super().command()
        if self.viewer:
            cmd = [c for c in cmd if c != "--no-viewer"] + ["--viewer-port", "0"]
        return cmd

    def api(self, method: str, path: str, body: dict | None = None):
        r = http.request(method, self.url + path, json=body, timeout=20)
        r.raise_for_status()
        return r.json() if r.content else None

    def status(self, method: str, path: str, body: dict | None = None) -> tuple[int, dict | None]:
        r = http.request(method, self.url + path, json=body, timeout=20)
        return r.status_code, (r.json() if r.content else None)


_shared: tuple | None = None  # (Playwright, Browser): this test process's Chromium


def shared_chromium():
    """This test process's headless Chromium, launched at its first use (about 1.2 s of CPU a launch; every
    test opens its pages in browser contexts of its own, which share no cookies, storage or cache)."""
    global _shared
    if _shared is None or not _shared[1].is_connected():
        close_shared_chromium()
        p = sync_api.sync_playwright().start()
        _shared = (p, p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS))
    return _shared[1]


def close_shared_chromium() -> None:
    global _shared
    if _shared is not None:
        p, b = _shared
        _shared = None
        with contextlib.suppress(Exception):
            b.close()
        with contextlib.suppress(Exception):
            p.stop()


@contextlib.contextmanager
def chromium():
    """The shared Chromium for a block: the browser contexts opened in it are closed at its end."""
    b = shared_chromium()
    before = set(b.contexts)
    try:
        yield b
    finally:
        for context in [c for c in b.contexts if c not in before]:
            with contextlib.suppress(Exception):
                context.close()


class Pages:
    """Opens pages (each in its own browser context: two tabs of two people), checks them at the end."""

    def __init__(self, browser, request) -> None:
        self.browser = browser
        self.request = request
        self.opened: list[tuple] = []
        self.failed_before = request.session.testsfailed

    def new(self, width: int = 1366, height: int = 900):
        if not self.browser.is_connected():  # closed for a test that is not a browser's (tests/conftest.py)
            self.browser = shared_chromium()
        context = self.browser.new_context(viewport={"width": width, "height": height}, accept_downloads=True)
        pg = context.new_page()
        errors: list[str] = []
        pg.on("pageerror", lambda e: errors.append(str(e)))
        pg.set_default_timeout(15_000)
        self.opened.append((context, pg, errors))
        return pg

    def close(self) -> None:
        failed = self.request.session.testsfailed > self.failed_before
        errors = []
        for i, (context, pg, errs) in enumerate(self.opened):
            if failed:
                ARTIFACTS.mkdir(exist_ok=True)
                name = re.sub(r"[^A-Za-z0-9_.-]+", "_", self.request.node.name) + f"-{i}"
                with contextlib.suppress(Exception):  # a failed screenshot must not hide the real failure
                    pg.screenshot(path=str(ARTIFACTS / f"{name}.png"), full_page=True)
                    (ARTIFACTS / f"{name}.errors.txt").write_text("\n".join(errs))
            errors += errs
            with contextlib.suppress(Exception):
                context.close()
        assert not errors, f"JavaScript errors on the page: {errors}"


def wait_for(pred, timeout_s: float = 15.0, what: str = "condition"):
    return shared_wait_for(pred, timeout_s, what, poll_s=0.1)


def live_trial_id(pg):
    return pg.evaluate("() => window.tankside.live.trial && window.tankside.live.trial.id")


def box(locator) -> dict:
    """The element's box in CSS pixels of the viewport (x, y, width, height)."""
    b = locator.bounding_box()
    assert b is not None, "the element is not rendered"
    return b


def in_viewport(locator, width: int, height: int) -> bool:
    b = box(locator)
    return b["x"] >= 0 and b["y"] >= 0 and b["x"] + b["width"] <= width and b["y"] + b["height"] <= height
