"""A queue per tank in the panel, in headless Chromium against a real service: the queue page queues a
trial to a chosen tank, shows each queued trial's tank and starts it there; the live page shows the
queue of the tank it follows."""

from __future__ import annotations

import pytest

from tests.support.panel_browser import PanelServer, expect, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-tank-queues")
    cfg = fast_config(d, acclimatisation_s=2.0)  # the door prompt after 2 s of simulated time
    srv = PanelServer(d / "data", config=cfg, speed=4.0, tank="sim-manual")
    srv.start()
    srv.api("POST", "/api/tanks", {"name": "qb", "kind": "sim-manual"})
    yield srv
    srv.stop()


def test_the_queue_page_queues_to_a_tank_and_starts_the_trial_there(server, pages):
    tags = [unique("Q") for _ in range(2)]
    fish = [server.api("POST", "/api/fish", {"tag": t, "arrived_on": "2000-01-01"}) for t in tags]
    exp = server.api("POST", "/api/experiments", {"name": unique("PerTank"), "control_mode": "fixed",
                                                  "trial_duration_s": 60})
    pg = pages.new()
    pg.goto(server.url + "/#/queue")
    section = pg.get_by_role("region", name=f"Experiment {exp['name']}")
    one = section.get_by_role("form", name=f"Queue a trial in {exp['name']}")
    one.get_by_label("Fish").select_option(label=tags[0])
    one.get_by_label("Queue to tank").select_option("qb")
    one.get_by_role("button", name="Queue a trial").click()
    queued = section.get_by_role("table").filter(has_text="Queued (1)")
    expect(queued).to_be_visible()
    expect(queued.get_by_role("row").nth(1)).to_contain_text("qb")
    (t,) = server.api("GET", f"/api/trials?status=queued&experiment_id={exp['id']}")
    assert t["queued_tank"] == "qb" and t["fish_id"] == fish[0]["id"]
    # the live page of the default tank does not offer it: its queue is empty
    live = pages.new()
    live.goto(server.url + "/#/live")
    expect(live.get_by_label("Tank", exact=True)).to_have_value("default")
    expect(live.get_by_text("The queue of tank default is empty")).to_be_visible()
    live.get_by_label("Tank", exact=True).select_option("qb")
    expect(live.get_by_text(f"trial #{t['id']}").first).to_be_visible()
    expect(live.get_by_text("(queued to tank qb)")).to_be_visible()
    # the panel shows the default tank, but Start next runs the trial on the tank it is queued to
    expect(section.get_by_text(f"Next: trial #{t['id']} ({tags[0]}, {t['mode']}) on tank qb")).to_be_visible()
    section.get_by_role("button", name="Start next trial").click()
    pg.wait_for_url("**/#/live")
    started = server.api("GET", f"/api/trials/{t['id']}")
    assert started["status"] == "running" and started["tank"] == "qb"
    expect(pg.get_by_label("Tank", exact=True)).to_have_value("qb")  # the live page follows that tank
    wait_for(lambda: pg.evaluate("() => window.tankside.live.trial && window.tankside.live.trial.id") == t["id"],
             15, "the live page following the trial on qb")
    server.api("POST", f"/api/trials/{t['id']}/abort")


def test_the_banner_shows_the_prompts_waiting_on_every_tank_with_its_name(server, pages):
    f = server.api("POST", "/api/fish", {"tag": unique("P"), "arrived_on": "2000-01-01"})
    exp = server.api("POST", "/api/experiments", {"name": unique("Prompts"), "control_mode": "fixed",
                                                  "trial_duration_s": 60})
    t = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": f["id"], "tank": "qb"})
    try:
        pg = pages.new()
        pg.goto(server.url + "/#/fish")
        expect(pg.get_by_label("Tank", exact=True)).to_have_value("default")  # the panel follows the default tank
        server.api("POST", f"/api/trials/{t['id']}/start")  # on qb, the tank it is queued to
        banner = pg.get_by_role("region", name="Prompts for the experimenter")
        others = banner.get_by_role("list", name="Prompts waiting on other tanks")
        expect(others).to_contain_text("Tank qb:", timeout=20_000)
        expect(others).to_contain_text(f"(trial #{t['id']})")
        expect(banner).to_contain_text("A prompt is waiting on tank qb")
        others.get_by_role("button", name=f"(tank qb, trial #{t['id']})").click()
        wait_for(lambda: any(p["kind"] == "door_opened" and p["acknowledged"]
                             for p in server.api("GET", f"/api/trials/{t['id']}")["prompts"]),
                 15, "the door acknowledged on tank qb from the banner")
        expect(others).to_be_hidden(timeout=10_000)
    finally:
        server.api("POST", f"/api/trials/{t['id']}/abort")
