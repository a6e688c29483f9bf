"""The trial page's layout in headless Chromium against a real service: at 1366 x 768 and 900 x 650 the
replay's slider, the tank and the scores chart fit on one screen together (at 1366 x 768 without scrolling), the chart's time axis starts near
the trial clock's start (not at the acclimatisation), and the body-size question does not push the tank's
lower edge off the screen of the live page."""

from __future__ import annotations

import pytest

from tests.support.panel_browser import PanelServer, box, expect, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-layout")
    with PanelServer(d / "data", config=fast_config(d, acclimatisation_s=120.0, trial_duration_s=60.0), speed=100.0) as srv:
        yield srv


@pytest.mark.parametrize("width, height", [(1366, 768), (900, 650)])
def test_slider_tank_and_chart_together_and_the_question_leaves_the_tank_on_screen(server, pages, width, height):
    exp = server.api("POST", "/api/experiments", {"name": unique("layout"), "control_mode": "fixed", "trial_duration_s": 60})
    fish = server.api("POST", "/api/fish", {"tag": unique("L")})
    t = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
    pg = pages.new(width=width, height=height)
    pg.goto(f"{server.url}/#/live")
    server.api("POST", f"/api/trials/{t['id']}/start")
    wait_for(lambda: server.api("GET", f"/api/trials/{t['id']}")["status"] == "completed", 120, "the trial's end")
    notice = pg.get_by_role("region", name=f"Body size of fish {fish['tag']}")
    expect(notice).to_be_visible()
    canvas = box(pg.locator("canvas.tank"))
    assert canvas["y"] + canvas["height"] <= height + 1, (canvas, height)

    notice.get_by_role("button", name="Later").click()
    pg.goto(f"{server.url}/#/trials/{t['id']}")
    slider = pg.get_by_label("Replay time (s since the fish was placed)")
    expect(slider).to_be_visible()
    chart = pg.locator(".chart canvas").first
    expect(chart).to_be_visible()
    # together on one screen: from the highest top to the lowest of (the tank's bottom, the chart's first 60 px)
    s, t, c = box(slider), box(pg.locator("canvas.tank")), box(chart)
    top, bottom = min(s["y"], t["y"], c["y"]), max(s["y"] + s["height"], t["y"] + t["height"], c["y"] + 60)
    assert bottom - top <= height, (s, t, c, height)
    if height >= 768:  # and, on a laptop's screen, without scrolling
        assert bottom <= height, (s, t, c, height)
    x_min = pg.evaluate("() => { const c = document.querySelector('.chart .uplot'); return window.tankside.replay.chart.plot.scales.x.min; }")
    assert x_min > 100, f"the chart's time axis starts at {x_min} s, in the acclimatisation (120 s)"
    pg.get_by_label("Show the whole recording (with the acclimatisation)").check()
    assert pg.evaluate("() => window.tankside.replay.chart.plot.scales.x.min") < 1
