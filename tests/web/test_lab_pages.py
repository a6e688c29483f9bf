"""Pages tell the truth whatever tank they follow (headless Chromium, a real service with two tanks): a note
and an exclusion made on a finished trial of tank b reach the trial's page and the results page of a
panel following the default tank (the lab-wide ``record`` message, docs/api.md); the queue page of that
panel says that tank b runs a trial started after the page was opened, and which, and shows the trials
queued and moved elsewhere after it was opened (fetching once at start, once per edit); the body size of a
trial that ended on tank b is asked for there as on a fresh page, and answering it in one tab takes the
question away in the other."""

from __future__ import annotations

import pytest

from urllib.parse import urlparse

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


# After each change the results page fetches the results again, which the service computes anew (the note
# changes them too: notes are in the CSV and the report), and its six figures with them; in a loaded CI run
# the note's and the exclusion's recomputations took the service longer than playwright's 5 s.
RESULTS_AGAIN_MS = 20000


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
    expect(results_page.get_by_text("1 trial(s) left out")).to_be_visible(timeout=RESULTS_AGAIN_MS)
    expect(results_page.get_by_role("region", name="Trials")).not_to_contain_text(f"Trial #{t['id']}")
    # and included again
    server.api("PATCH", f"/api/trials/{t['id']}", {"excluded": False})
    expect(trial_page.get_by_role("button", name="Exclude from the results")).to_be_visible()
    expect(results_page.get_by_role("region", name="Trials")).to_contain_text(f"Trial #{t['id']}",
                                                                              timeout=RESULTS_AGAIN_MS)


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


def test_a_queue_edit_made_elsewhere_shows_on_an_open_queue_page(server, pages):
    """Queued and moved through the API (another tab, another person) after the page was opened: the page
    shows it without a reload, and it fetched once at its start (not again at the stream's first open) and
    once for the edit."""
    f = [server.api("POST", "/api/fish", {"tag": unique("QE"), "arrived_on": "2000-01-01"}) for _ in range(2)]
    e = server.api("POST", "/api/experiments", {"name": unique("queue-edit"), "control_mode": "fixed"})
    pg = pages.new()
    fetches = []  # the queue page's fetch: GET /api/experiments (the list), once per show
    pg.on("request", lambda r: fetches.append(r.url) if urlparse(r.url).path == "/api/experiments" else None)
    pg.goto(f"{server.url}/#/queue")
    expect(pg.locator("#connection")).to_have_text("Live: connected")
    section = pg.get_by_role("region", name=f"Experiment {e['name']}")
    expect(section).to_contain_text("Queued: none.")

    t = server.api("POST", f"/api/experiments/{e['id']}/trials", {"fish_id": f[0]["id"], "tank": "b"})
    queued = section.get_by_role("table").filter(has_text="Queued (1)")
    expect(queued.get_by_role("row").nth(1)).to_contain_text(f"#{t['id']} {f[0]['tag']}")
    assert len(fetches) == 2, fetches  # the start, and the edit

    later = server.api("POST", f"/api/experiments/{e['id']}/trials/batch", {"fish_ids": [f[1]["id"]]})[0]
    queued = section.get_by_role("table").filter(has_text="Queued (2)")
    expect(queued.get_by_role("row").nth(2)).to_contain_text(f"#{later['id']}")
    server.api("POST", f"/api/trials/{later['id']}/move", {"position": 1})
    expect(queued.get_by_role("row").nth(1)).to_contain_text(f"#{later['id']}")
    for x in (t, later):
        server.api("POST", f"/api/trials/{x['id']}/abort")
    expect(section).to_contain_text("Queued: none.")


def test_a_trial_ended_on_tank_b_asks_for_the_body_size_in_every_tab_and_an_answer_clears_it(server, pages):
    """Two tabs following the default tank: tank b's trial ends; each asks for the fish's body size as a
    freshly loaded page does (web/bodysize.js askForUnmeasured); answered in one, the other's question goes."""
    t, _ = queue_one(server, duration_s=600)
    tabs = [following_default(pages, f"{server.url}/#/queue") for _ in range(2)]
    server.api("POST", f"/api/trials/{t['id']}/start", {"tank": "b"})
    wait_for(lambda: server.api("GET", f"/api/trials/{t['id']}")["status"] == "running", 30, "the trial to run on tank b")
    server.api("POST", f"/api/trials/{t['id']}/stop")
    notices = [pg.get_by_role("region", name=f"Body size of fish {t['fish_tag']}") for pg in tabs]
    for n in notices:
        expect(n).to_be_visible()
    tabs[0].locator(f"#bs-{t['id']}").fill("21,5")
    notices[0].get_by_role("button", name="Save body size").click()
    expect(notices[0]).to_contain_text("is 21.5 mm long")
    expect(notices[1]).to_have_count(0)
    assert [s["standard_length_mm"] for s in server.api("GET", f"/api/fish/{t['fish_id']}/body-sizes")] == [21.5]


def test_session_fields_recorded_elsewhere_show_and_what_is_being_typed_stays(server, pages):
    """Another tab records session fields and adds a note: the open trial page shows the values, except in a
    field being typed in, and the note being typed keeps its keystrokes and the focus."""
    f = server.api("POST", "/api/fish", {"tag": unique("SF"), "arrived_on": "2000-01-01"})
    e = server.api("POST", "/api/experiments", {"name": unique("session"), "control_mode": "fixed"})
    assert [x["name"] for x in e["session_field_types"]] == ["experimenter", "water temperature"]  # the defaults
    t = server.api("POST", f"/api/experiments/{e['id']}/trials", {"fish_id": f["id"]})
    pg = following_default(pages, f"{server.url}/#/trials/{t['id']}")
    experimenter = pg.get_by_role("textbox", name="experimenter")
    temperature = pg.get_by_label("water temperature (°C)")
    note = pg.get_by_label("Note", exact=True)
    experimenter.fill("Bo")  # typed, not saved
    note.click()
    pg.keyboard.type("half a note")
    server.api("PATCH", f"/api/trials/{t['id']}", {"session": {"experimenter": "Ada", "water temperature": "26,5"}})
    expect(temperature).to_have_value("26.5")
    expect(experimenter).to_have_value("Bo")
    server.api("POST", f"/api/trials/{t['id']}/events", {"type": "note", "text": "from the other tab"})
    expect(pg.get_by_role("region", name="Events")).to_contain_text("from the other tab")
    expect(note).to_have_value("half a note")
    expect(note).to_be_focused()
    pg.keyboard.type(" more")
    expect(note).to_have_value("half a note more")
    # this page's own save: the values as stored, "Saved." stays
    experimenter.fill("Cy")
    temperature.fill("27,5")
    pg.get_by_role("button", name="Save session fields").click()
    expect(pg.get_by_text("Saved.")).to_be_visible()
    expect(temperature).to_have_value("27.5")
    assert server.api("GET", f"/api/trials/{t['id']}")["session"] == {"experimenter": "Cy", "water temperature": 27.5}
    server.api("POST", f"/api/trials/{t['id']}/abort")
