"""What the panel learns from the service's live state instead of working it out from outside, in headless
Chromium against a real service with two tanks: the camera view asks for pictures only when the tank's live
state says the trial gives them; the banner shows the prompts of another tank from the live connection
(GET /api/tanks refused meanwhile) and drops them when they are answered; and the 3-D view's cookie
follows the saved token (changed: updated; cleared: gone); and a slow catch-up answer from before a trial
started does not hide the trial the stream has pushed since."""

from __future__ import annotations

import re
import time

import pytest

from tests.support.panel_browser import PanelServer, expect, live_trial_id, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-live-push")
    cfg = fast_config(d, acclimatisation_s=6.0, trial_duration_s=600.0)  # the door prompt after 6 s (1.5 s)
    srv = PanelServer(d / "data", config=cfg, speed=4.0, tank="sim-manual", viewer=True)
    srv.start()
    srv.api("POST", "/api/tanks", {"name": "b", "kind": "sim-manual"})  # tracked from the simulation's truth
    yield srv
    srv.stop()


def start_one(server, tank: str) -> int:
    f = server.api("POST", "/api/fish", {"tag": unique("push"), "arrived_on": "2000-01-01"})
    e = server.api("POST", "/api/experiments", {"name": unique("push"), "control_mode": "fixed", "trial_duration_s": 600})
    t = server.api("POST", f"/api/experiments/{e['id']}/trials", {"fish_id": f["id"], "tank": tank})
    return server.api("POST", f"/api/trials/{t['id']}/start", {"tank": tank})["id"]


def test_the_camera_view_asks_for_no_picture_when_the_trial_has_none(server, pages):
    tid = start_one(server, "default")  # tracked from the simulation's truth: no camera
    try:
        pg = pages.new()
        asked: list[str] = []
        pg.on("request", lambda r: asked.append(r.url) if "/camera.jpg" in r.url else None)
        pg.goto(server.url + "/#/live")
        wait_for(lambda: pg.evaluate("() => window.tankside.live.trial && window.tankside.live.trial.id") == tid,
                 15, "the live page following the trial")
        assert pg.evaluate("() => window.tankside.live.camera") is False
        card = pg.get_by_role("region", name="Camera and tracking")
        expect(card).to_contain_text("Tank default: no camera picture for this trial")
        time.sleep(2.5)  # ten ticks of the camera view (every 250 ms)
        expect(card).to_contain_text("no camera picture for this trial")
        assert asked == [], asked
    finally:
        server.api("POST", f"/api/trials/{tid}/abort")


def test_the_banner_shows_another_tanks_prompt_from_the_live_connection(server, pages):
    pg = pages.new()
    pg.goto(server.url + "/#/fish")
    expect(pg.get_by_label("Tank", exact=True)).to_have_value("default")  # the panel follows the default tank
    wait_for(lambda: pg.evaluate("() => window.tankside.live.connection") == "connected", 15, "the live connection")
    polled: list[str] = []
    pg.route("**/api/tanks", lambda route: (polled.append(route.request.url), route.abort()))  # no polling to lean on
    tid = start_one(server, "b")
    try:
        banner = pg.get_by_role("region", name="Prompts for the experimenter")
        others = banner.get_by_role("list", name="Prompts waiting on other tanks")
        wait_for(lambda: server.api("GET", "/api/live?tank=b")["pending_prompts"], 20, "the door prompt on tank b")
        expect(others).to_contain_text("Tank b:", timeout=4_000)  # pushed: about a second at most
        expect(others).to_contain_text(f"(trial #{tid})")
        expect(banner).to_contain_text("A prompt is waiting on tank b")
        server.api("POST", f"/api/trials/{tid}/events", {"type": "door_opened"})  # answered elsewhere
        expect(others).to_be_hidden(timeout=4_000)
        expect(banner).to_be_hidden()
    finally:
        server.api("POST", f"/api/trials/{tid}/abort")


def test_the_3d_views_cookie_follows_the_saved_token(server, pages):
    pg = pages.new()
    viewer = server.url + "/viewer/"
    # The 3-D view's own page (viser: a large bundle and WebGL in software) is a same-origin iframe, so it runs
    # on this page's one main thread: loading it starved the page on a loaded machine, and the next click
    # ("Save token") timed out. What this test needs of the view is its request and the cookie that request
    # carries, so the request is recorded and not answered; tests/web/test_viewer.py loads the real view.
    asked: list[str] = []

    def hold_the_view(route):
        if route.request.is_navigation_request():
            asked.append(route.request.headers.get("cookie", ""))
        route.abort()

    pg.route(re.compile(r"/viewer/"), hold_the_view)

    def save_token(value: str) -> None:
        form = pg.locator("#token-form")
        if not form.is_visible():
            pg.get_by_text("Access token", exact=True).click()
        pg.get_by_label("Token", exact=True).fill(value)
        pg.get_by_role("button", name="Save token").click()

    def cookie() -> list[tuple]:
        return [(c["name"], c["value"], c["path"]) for c in pg.context.cookies(viewer)]

    pg.goto(server.url + "/#/live")
    save_token("first-token-123")
    pg.get_by_text("3D view", exact=True).click()
    expect(pg.get_by_title("3D view of the tank (viser)")).to_be_visible()
    assert cookie() == [("tankside_token", "first-token-123", "/viewer")]
    wait_for(lambda: pg.wait_for_timeout(50) or asked, 10, "the 3-D view's request")
    assert "tankside_token=first-token-123" in asked[-1]  # the view's own request carries the copy
    save_token("second-token-456")  # changed: the copy follows at once
    assert cookie() == [("tankside_token", "second-token-456", "/viewer")]
    save_token("")  # cleared: the copy is gone at once
    assert cookie() == []
    # after a reload, on another page, the panel still knows where the copy is
    save_token("third-token-789")
    pg.get_by_text("3D view", exact=True).click()  # closed, and opened again: the cookie set anew
    expect(pg.get_by_title("3D view of the tank (viser)")).to_have_count(0)
    pg.get_by_text("3D view", exact=True).click()
    wait_for(lambda: cookie() == [("tankside_token", "third-token-789", "/viewer")], 5, "the cookie set anew")
    wait_for(lambda: pg.wait_for_timeout(50) or len(asked) == 2, 10, "the reopened view's request")
    assert "tankside_token=third-token-789" in asked[-1]
    pg.goto(server.url + "/#/fish")
    pg.reload()
    save_token("")
    assert cookie() == []


def test_a_slow_catch_up_answer_does_not_hide_a_trial_pushed_since(server, pages):
    # The live connection catches up with GET /api/live when it opens. On a busy machine that answer can come
    # after the trial has started and the stream has pushed it: the answer (no trial yet) must not replace
    # the pushed trial (CI once saw the page receive the trial's telemetry for 60 s with no trial shown).
    pg = pages.new()
    held = []

    def hold_the_first(route):
        if not held:
            held.append(route)
        else:
            route.continue_()

    pg.route(re.compile(r"/api/live\?"), hold_the_first)
    pg.goto(server.url + "/#/live")
    wait_for(lambda: pg.evaluate("() => window.tankside.live.connection") == "connected", 10, "the live connection")
    # the route handler runs only while Playwright is called: let it run while waiting (a bare check of
    # ``held`` saw the request only when it had come before the connection was seen as open)
    wait_for(lambda: pg.wait_for_timeout(50) or held, 10, "the page catching up")
    answer = held[0].fetch()  # the service's answer now, before the trial starts
    assert answer.json()["running"] is False  # it says: no trial
    tid = start_one(server, "default")
    try:
        wait_for(lambda: live_trial_id(pg) == tid, 15, "the pushed trial on the page")
        held[0].fulfill(response=answer)  # the old answer arrives now
        pg.wait_for_timeout(500)
        assert live_trial_id(pg) == tid
        expect(pg.get_by_text(f"trial {tid}", exact=False).first).to_be_visible()
    finally:
        server.api("POST", f"/api/trials/{tid}/abort")
