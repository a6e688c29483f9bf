"""The panel with several tanks, in headless Chromium against a real service: the tank switcher and the
overview of all tanks on the live page, the camera view with the tracking drawn over it, the calibration
by clicking four corners on a snapshot (and corners refused with the reason), and the emergency stop
from another page than the live one."""

from __future__ import annotations

import pytest

from tests.support.panel_browser import PanelServer, expect, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-tanks")
    cfg = fast_config(d, acclimatisation_s=30.0)  # the door prompt after 30 s of simulated time
    srv = PanelServer(d / "data", config=cfg, speed=10.0, tank="sim-manual")
    srv.start()
    srv.api("POST", "/api/tanks", {"name": "b", "kind": "sim-manual", "tracking": "camera",
                                   "config": {"camera": {"resolution_px": 320}}})
    yield srv
    srv.stop()


def queue_one(server) -> int:
    f = server.api("POST", "/api/fish", {"tag": unique("f"), "arrived_on": "2000-01-01"})
    e = server.api("POST", "/api/experiments", {"name": unique("e"), "control_mode": "fixed", "trial_duration_s": 60})
    return server.api("POST", f"/api/experiments/{e['id']}/trials", {"fish_id": f["id"]})["id"]


def test_the_tank_switcher_follows_another_tank_and_shows_its_camera(server, pages):
    tid = queue_one(server)
    server.api("POST", f"/api/trials/{tid}/start", {"tank": "b"})
    try:
        pg = pages.new()
        pg.goto(server.url + "/#/live")
        switcher = pg.get_by_label("Tank", exact=True)
        expect(switcher).to_have_value("default")
        overview = pg.get_by_role("list", name="All tanks")
        expect(overview.locator("li[data-tank='b']")).to_contain_text(f"trial {tid}")
        expect(overview.locator("li[data-tank='default']")).to_contain_text("idle")
        switcher.select_option("b")
        wait_for(lambda: pg.evaluate("() => window.tankside.live.trial && window.tankside.live.trial.id") == tid,
                 15, "the live page following tank b's trial")
        # the camera picture of tank b with the calibration grid and the tracking drawn over it
        img = pg.locator("img.camera-img")
        # both widths in one read of a loaded picture: the page replaces the picture every few hundred ms, and
        # between two reads a new one may be loading (naturalWidth 0; seen once in a CI run). The frame is shown
        # only after the load event, which also sizes the overlay: a decoded picture is `complete` before its load
        # event has run (a CI run read the overlay's default 300 px width beside a 320 px picture)
        overlay_w, picture_w = wait_for(lambda: pg.evaluate(
            "() => { const i = document.querySelector('img.camera-img'); "
            "return i && i.complete && i.naturalWidth > 0 && !i.parentElement.hidden ? "
            "[document.querySelector('canvas.camera-overlay').width, i.naturalWidth] : null }"), 15, "the camera picture")
        assert overlay_w == picture_w
        drawn = pg.evaluate("""() => { const c = document.querySelector('canvas.camera-overlay');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
            for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; }""")
        assert drawn > 100, drawn  # grid lines and outlines
        expect(img).to_be_visible()
        expect(pg.get_by_text("Identity confidence")).to_be_visible()
        # the choice is kept for the next page load
        pg.reload()
        expect(pg.get_by_label("Tank", exact=True)).to_have_value("b")
    finally:
        server.api("POST", f"/api/trials/{tid}/abort")


def test_calibration_by_clicking_four_corners_on_the_snapshot(server, pages):
    pg = pages.new()
    pg.goto(server.url + "/#/tanks/b")
    pg.get_by_role("button", name="Take snapshot").click()
    canvas = pg.locator("canvas.calibration")
    expect(canvas).to_have_attribute("data-camera-width", "320")
    b = canvas.bounding_box()
    scale = b["width"] / 320.0

    def click(points):
        pg.get_by_role("button", name="Clear corners").click()
        for x, y in points:
            canvas.click(position={"x": x * scale, "y": y * scale})

    # counter-clockwise: refused by the service with the reason, nothing stored
    click([(20, 20), (20, 300), (300, 300), (300, 20)])
    pg.get_by_role("button", name="Save corners").click()
    expect(pg.get_by_role("alert").filter(has_text="counter-clockwise")).to_be_visible()
    assert server.api("GET", "/api/tanks/b")["corners"] is None
    # clockwise from the top-left: saved, the grid drawn back on the picture
    canvas.hover(position={"x": 100 * scale, "y": 100 * scale})  # the zoom follows the pointer
    click([(20, 22), (300, 20), (302, 300), (18, 298)])
    expect(pg.locator(".corners-text")).to_contain_text("Corners: 2")
    pg.get_by_role("button", name="Save corners").click()
    expect(pg.get_by_text("Corners saved to tank b.")).to_be_visible()
    corners = server.api("GET", "/api/tanks/b")["corners"]
    pts = [tuple(float(v) for v in p.split(",")) for p in corners.split(";")]
    for (x, y), (ex, ey) in zip(pts, [(20, 22), (300, 20), (302, 300), (18, 298)]):
        assert abs(x - ex) < 2 and abs(y - ey) < 2, corners
    pg.get_by_role("button", name="Take background").click()
    expect(pg.get_by_text("Background saved to tank b")).to_be_visible()
    assert server.api("GET", "/api/tanks/b")["background"] == "backgrounds/b.png"
    server.api("PATCH", "/api/tanks/b", {"corners": None})


def test_the_emergency_stop_works_from_any_page(server, pages):
    tid = queue_one(server)
    server.api("POST", f"/api/trials/{tid}/start")  # the default tank
    pg = pages.new()
    pg.goto(server.url + "/#/fish")
    pg.get_by_label("Tank", exact=True).select_option("default")
    pg.get_by_role("button", name="Emergency stop").click()
    expect(pg.get_by_text(f"Emergency stop: trial {tid} on tank default stopped")).to_be_visible()
    t = server.api("GET", f"/api/trials/{tid}")
    assert t["status"] == "stopped" and "emergency stop" in t["end_reason"]


def test_a_tank_is_added_and_edited_in_the_panel(server, pages):
    pg = pages.new()
    pg.goto(server.url + "/#/tanks")
    pg.get_by_label("Name", exact=True).fill("room-c")
    pg.get_by_role("button", name="Add tank").click()
    # the calibration card names its tank too ("Calibration of tank room-c", docs/web.md): the page title is
    # the heading that is exactly "Tank room-c"
    expect(pg.get_by_role("heading", name="Tank room-c", exact=True)).to_be_visible()
    pg.get_by_label("Kind").select_option("real")
    pg.get_by_role("button", name="Save set-up").click()
    expect(pg.get_by_role("alert").filter(has_text="a real tank needs camera")).to_be_visible()
    assert server.api("GET", "/api/tanks/room-c")["kind"] == "sim"  # nothing stored
    pg.get_by_label("Kind").select_option("sim-manual")
    pg.get_by_label("Description").fill("room C, by the window")
    pg.get_by_role("button", name="Save set-up").click()
    expect(pg.get_by_text("Set-up of tank room-c saved.")).to_be_visible()
    t = server.api("GET", "/api/tanks/room-c")
    assert t["kind"] == "sim-manual" and t["description"] == "room C, by the window"
    pg.goto(server.url + "/#/tanks")
    pg.get_by_label("Name", exact=True).fill("room-c")
    pg.get_by_role("button", name="Add tank").click()
    expect(pg.get_by_role("alert").filter(has_text="exists already")).to_be_visible()


def test_set_up_changes_made_before_the_page_has_loaded_are_kept(server, pages):
    # the tank page draws its form at once and fills it when GET /api/tanks/NAME answers: an experimenter who
    # picks a kind before that answer must not see the choice reset to the stored one (and saved unnoticed)
    server.api("POST", "/api/tanks", {"name": "room-d", "kind": "sim"})
    pg = pages.new()
    held = []

    def hold_the_first_get(route):
        if route.request.method == "GET" and not held:
            held.append(route)  # answered below, after the experimenter's choice
        else:
            route.continue_()

    pg.route("**/api/tanks/room-d", hold_the_first_get)
    pg.goto(server.url + "/#/tanks/room-d")
    # the calibration card names its tank too ("Calibration of tank room-d", docs/web.md): the page title is
    # the heading that is exactly "Tank room-d"
    expect(pg.get_by_role("heading", name="Tank room-d", exact=True)).to_be_visible()
    wait_for(lambda: held, 10, "the page asking for the tank")
    pg.get_by_label("Kind").select_option("real")
    held[0].continue_()
    pg.wait_for_timeout(300)  # the answer has filled the rest of the form
    assert pg.get_by_label("Kind").input_value() == "real"
    pg.get_by_role("button", name="Save set-up").click()
    expect(pg.get_by_role("alert").filter(has_text="a real tank needs camera")).to_be_visible()
    assert server.api("GET", "/api/tanks/room-d")["kind"] == "sim"  # refused, nothing stored
