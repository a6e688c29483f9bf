"""Pages tell the truth whatever tank they follow (headless Chromium, a real service with two tanks): a note
and an exclusion made on a finished trial of tank b reach the trial's page and the results page of a
panel following the default tank (the lab-wide ``record`` message, docs/api.md); the queue page of that
panel says that tank b runs a trial started after the page was opened, and which."""

from __future__ import annotations

import pytest

from tests.support.panel_browser import PanelServer, expect, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-lab-pages")
    srv = PanelServer(d / "data", config=fast_config(d, trial_duration_s=60.0), speed=20.0)
    srv.start()
    srv.api("POST", "/api/tanks", {"name": "b", "kind": "sim"})
    yield srv
    srv.stop()


def queue_one(server, duration_s: int = 60) -> tuple[dict, dict]:
    """A trial queued to tank b in an experiment of its own: (the trial, the experiment)."""
    f = server.api("POST", "/api/fish", {"tag": unique("LP"), "arrived_on": "2000-01-01"})
    e = server.api("POST", "/api/experiments", {"name": unique("lab"), "control_mode": "fixed", "trial_duration_s": duration_s})
    return server.api("POST", f"/api/experiments/{e['id']}/trials", {"fish_id": f["id"], "tank": "b"}), e


def following_default(pages, url: str):
    pg = pages.new()
    pg.goto(url)
    expect(pg.locator("#connection")).to_have_text("Live: connected")
    assert pg.evaluate("() => window.tankside.live.tank") == "default"
    return pg


def test_a_note_and_an_exclusion_on_tank_b_reach_a_page_following_the_default_tank(server, pages):
    t, _ = queue_one(server)
    server.api("POST", f"/api/trials/{t['id']}/start", {"tank": "b"})
    wait_for(lambda: server.api("GET", f"/api/trials/{t['id']}")["status"] == "completed", 120, "the trial's end on tank b")
    trial_page = following_default(pages, f"{server.url}/#/trials/{t['id']}")
    events = trial_page.get_by_role("region", name="Events")
    expect(events).to_contain_text("The trial ended")
    results_page = following_default(pages, f"{server.url}/#/experiments/{t['experiment_id']}/results")
    expect(results_page.get_by_role("region", name="Trials")).to_contain_text(f"Trial #{t['id']}")

    server.api("POST", f"/api/trials/{t['id']}/events", {"type": "note", "text": "the water was cloudy"})
    expect(events).to_contain_text("the water was cloudy")
    server.api("PATCH", f"/api/trials/{t['id']}", {"excluded": True, "excluded_reason": "the fish jumped"})
    expect(trial_page.get_by_role("region", name="In the results")).to_contain_text("Excluded by the experimenter: the fish jumped")
    expect(results_page.get_by_text("1 trial(s) left out")).to_be_visible()
    expect(results_page.get_by_role("region", name="Trials")).not_to_contain_text(f"Trial #{t['id']}")
    # and included again
    server.api("PATCH", f"/api/trials/{t['id']}", {"excluded": False})
    expect(trial_page.get_by_role("button", name="Exclude from the results")).to_be_visible()
    expect(results_page.get_by_role("region", name="Trials")).to_contain_text(f"Trial #{t['id']}")


def test_the_queue_page_says_which_tank_runs_what(server, pages):
    t, exp = queue_one(server, duration_s=600)
    _, idle = queue_one(server)  # an experiment with nothing running
    pg = following_default(pages, f"{server.url}/#/queue")
    tanks = pg.get_by_label("What each tank runs")
    expect(tanks.locator("[data-tank='b']")).to_contain_text("b: idle")
    server.api("POST", f"/api/trials/{t['id']}/start", {"tank": "b"})  # after the page loaded
    try:
        expect(tanks.locator("[data-tank='b']")).to_contain_text(f"b: runs #{t['id']}")
        expect(tanks.locator("[data-tank='default']")).to_contain_text("default: idle")
        running = pg.get_by_role("region", name=f"Experiment {exp['name']}").get_by_role("table").filter(has_text="Running (1)")
        expect(running.get_by_role("row").nth(1)).to_contain_text("b")
        expect(pg.get_by_role("region", name=f"Experiment {idle['name']}")).to_contain_text(
            f"Running: none of this experiment's trials (tank b runs #{t['id']} of {exp['name']})")
    finally:
        server.api("POST", f"/api/trials/{t['id']}/abort")
    expect(tanks.locator("[data-tank='b']")).to_contain_text("b: idle")
