"""The live page counts down to the prompt the trial's worker names (its ``next_prompt`` messages and GET
/api/live ``next_prompt``), with no copy of the timeline: a real `tankside serve` process (simulated tank
whose prompts wait for the experimenter) and headless Chromium."""

from __future__ import annotations

import re

import pytest

from tests.support.panel_browser import PanelServer, expect
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]
SPEED = 20.0


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("vocab-panel")
    # the door prompt after 600 s of track time: 30 s of wall time at speed 20, long enough to open a page
    cfg = fast_config(d, acclimatisation_s=600.0, lid_prompt_after_s=20.0, box_prompt_after_s=20.0)
    srv = PanelServer(d / "data", config=cfg, speed=SPEED, tank="sim-manual")
    srv.start()
    yield srv
    srv.stop()


@pytest.mark.slow  # 30-40 s: 30 s of wall time before the prompt is due
def test_the_live_page_counts_down_to_the_workers_next_prompt(server, pages):
    assert "timeline" not in server.api("GET", "/api/meta")  # the panel cannot compute it itself
    pg = pages.new()
    pg.goto(server.url + "/#/live")
    box = pg.get_by_role("region", name="Prompts for the experimenter")
    expect(box).to_be_visible()
    fish = server.api("POST", "/api/fish", {"tag": unique("V"), "arrived_on": "2026-12-01"})
    exp = server.api("POST", "/api/experiments", {"name": unique("Vocab"), "control_mode": "fixed", "trial_duration_s": 600})
    t = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
    server.api("POST", f"/api/trials/{t['id']}/start")
    countdown = re.compile(r"Next prompt: “Open the door of the start box” in 0:[0-3]\d")
    expect(box).to_contain_text(countdown, timeout=10_000)
    nxt = server.api("GET", "/api/live")["next_prompt"]
    assert nxt["kind"] == "door_opened" and nxt["due_at_s"] == 600.0
    # a page opened now gets it from GET /api/live (the worker's last next_prompt)
    late = pages.new()
    late.goto(server.url + "/#/live")
    expect(late.get_by_role("region", name="Prompts for the experimenter")).to_contain_text(countdown, timeout=20_000)
    # someone on another page sees the countdown in the banner too
    other = pages.new()
    other.goto(server.url + "/#/fish")
    expect(other.get_by_role("heading", name="Fish", exact=True, level=1)).to_be_visible()
    expect(other.get_by_role("region", name="Prompts for the experimenter")).to_contain_text(countdown, timeout=20_000)
    # due: the button, and no countdown (the worker says no prompt is timed until the door is opened)
    expect(pg.get_by_role("button", name="Door opened")).to_be_visible(timeout=45_000)
    expect(box).not_to_contain_text("Next prompt", timeout=5_000)
    assert server.api("GET", "/api/live")["next_prompt"]["kind"] is None
    server.api("POST", f"/api/trials/{t['id']}/abort")
