"""The panel's words, in headless Chromium against a real service: a finished trial's events say what was
asked and done (no internal names such as "ack door_opened"), times in one format, the audit log as
when/who/what without API paths; #/trials/999 says not found; a trial taken off the queue says it never
started; the Replays page is in the navigation; the tank pages have visible headings and the
calibration names its tank; the camera card shows no broken picture."""

from __future__ import annotations

import re

import pytest

from tests.support.panel_browser import PanelServer, expect, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]
ONE_FORMAT = re.compile(r"^\d{4}-\d\d-\d\d \d\d:\d\d:\d\d$")


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-words")
    with PanelServer(d / "data", config=fast_config(d), speed=100.0) as srv:
        yield srv


def test_a_finished_trial_in_the_panels_words(server, pages):
    exp = server.api("POST", "/api/experiments", {"name": unique("words"), "control_mode": "fixed", "trial_duration_s": 20})
    fish = [server.api("POST", "/api/fish", {"tag": unique("W")}) for _ in range(2)]
    t = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish[0]["id"]})
    removed = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish[1]["id"]})
    server.api("POST", f"/api/trials/{removed['id']}/abort")
    server.api("POST", f"/api/trials/{t['id']}/start")
    wait_for(lambda: server.api("GET", f"/api/trials/{t['id']}")["status"] == "completed", 60, "the trial's end")
    pg = pages.new()
    pg.goto(f"{server.url}/#/trials/{t['id']}")
    events = pg.get_by_role("region", name="Events")
    expect(events).to_contain_text("Open the door of the start box")
    expect(events).to_contain_text("Door opened")
    expect(events).to_contain_text("The trial ended (completed)")
    text = events.inner_text()
    assert "door_opened" not in text and "ack" not in text.split() and "ended (" not in text.replace("The trial ended (", "")
    head = pg.locator("main section.card").first
    times = re.findall(r"(?:Queued|started|ended) ([^·\n]+?)(?: ·|\n|$)", head.inner_text())
    assert times and all(ONE_FORMAT.match(x.strip()) for x in times), times
    audit = pg.get_by_role("region", name="Audit log")
    expect(audit).to_contain_text("started it")
    assert "/api/" not in audit.inner_text() and "T" not in re.sub(r"[^0-9T:-]", " ", audit.inner_text()).split()
    # a trial taken off the queue, and one that does not exist
    pg.goto(f"{server.url}/#/trials/{removed['id']}")
    expect(pg.get_by_text("No track file: the trial never started.")).to_be_visible()
    pg.goto(f"{server.url}/#/trials/999")
    expect(pg.get_by_role("heading", level=1)).to_have_text("Trial #999 not found")
    expect(pg.get_by_role("alert").filter(has_text="Trial 999 not found")).to_be_visible()  # a sentence


def test_navigation_tank_headings_and_no_broken_camera_picture(server, pages):
    pg = pages.new()
    pg.goto(f"{server.url}/#/live")
    nav = pg.get_by_role("navigation", name="Pages")
    expect(nav.get_by_role("link", name="Replays")).to_be_visible()
    broken = pg.evaluate("() => [...document.querySelectorAll('img')].filter((i) => i.offsetParent !== null && !i.naturalWidth).length")
    assert broken == 0, "an image without a picture is shown (a broken-image icon)"
    pg.goto(f"{server.url}/#/tanks")
    expect(pg.get_by_role("heading", level=1, name="Tanks")).to_be_visible()
    pg.goto(f"{server.url}/#/tanks/default")
    expect(pg.get_by_role("heading", level=1, name="Tank default")).to_be_visible()
    expect(pg.get_by_role("heading", name="Calibration of tank default")).to_be_visible()
