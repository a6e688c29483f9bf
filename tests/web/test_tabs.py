"""Several open tabs tell the same truth (headless Chromium, a real service): a body size answered in one
tab takes the question away in the other; a note added on a finished trial's page in one tab appears on
the same page in the other; an exclusion made in one tab shows in the other; the queue page says which
tank runs what."""

from __future__ import annotations

import pytest

from tests.support.panel_browser import PanelServer, expect, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-tabs")
    with PanelServer(d / "data", config=fast_config(d, trial_duration_s=60.0), speed=20.0) as srv:
        yield srv


def test_two_tabs_agree_on_body_sizes_notes_and_exclusions(server, pages):
    exp = server.api("POST", "/api/experiments", {"name": unique("tabs"), "control_mode": "fixed", "trial_duration_s": 60})
    fish = server.api("POST", "/api/fish", {"tag": unique("TB")})
    t = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
    a, b = pages.new(), pages.new()
    for pg in (a, b):
        pg.goto(f"{server.url}/#/queue")
        expect(pg.locator("#connection")).to_have_text("Live: connected")
    server.api("POST", f"/api/trials/{t['id']}/start")
    expect(a.locator(".tanks-running")).to_contain_text(f"default: runs #{t['id']}")
    wait_for(lambda: server.api("GET", f"/api/trials/{t['id']}")["status"] == "completed", 120, "the trial's end")
    notice = lambda pg: pg.get_by_role("region", name=f"Body size of fish {fish['tag']}")  # noqa: E731
    expect(notice(a)).to_be_visible()
    expect(notice(b)).to_be_visible()
    notice(a).get_by_label("Standard length (mm)").fill("21,5")
    notice(a).get_by_role("button", name="Save body size").click()
    expect(notice(a)).to_contain_text("21.5 mm")
    expect(notice(b)).to_have_count(0)  # answered in the other tab: gone here too
    expect(a.locator(".tanks-running")).to_contain_text("default: idle")

    # the finished trial's page in both tabs: a note and an exclusion in one reach the other
    for pg in (a, b):
        pg.goto(f"{server.url}/#/trials/{t['id']}")
        expect(pg.get_by_role("region", name="Events")).to_be_visible()
    a.get_by_label("Note", exact=True).fill("water changed afterwards")
    a.get_by_role("button", name="Add note").click()
    expect(b.get_by_role("region", name="Events")).to_contain_text("water changed afterwards")
    counts = a.get_by_role("region", name="In the results")
    counts.get_by_role("button", name="Exclude from the results").click()
    expect(counts).to_contain_text("say why")  # a reason is required
    counts.get_by_label("Reason to exclude").fill("the fish jumped")
    counts.get_by_role("button", name="Exclude from the results").click()
    expect(counts).to_contain_text("Excluded by the experimenter: the fish jumped")
    expect(b.get_by_role("region", name="In the results")).to_contain_text("the fish jumped")
    assert server.api("GET", f"/api/experiments/{exp['id']}")["analysed"] == {"competent": 0, "fixed": 0}
