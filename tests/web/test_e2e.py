"""End-to-end tests of the browser panel: Debian's headless Chromium (Playwright) against a real
`tankside serve` process at high simulation speed, on the simulated tank whose prompts wait for the
experimenter ("sim-manual"), with a short-protocol configuration.

Elements are found by role and accessible name (the visible labels). A failing test leaves a screenshot
in test-artifacts/.
"""

from __future__ import annotations

import re
import time
import pytest

from tests.support.panel_browser import expect, wait_for
from tests.support.server_process import fast_config

SIM_SPEED = 20.0

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    """A service without the 3-D view: tests/web/test_viewer.py loads viser's client in the panel. Here it would
    share the panel's renderer thread (same-origin iframe) with software WebGL for the whole trial."""
    from tests.support.panel_browser import PanelServer

    d = tmp_path_factory.mktemp("web-e2e")
    # A short protocol: the door prompt falls due after 2 s; a fish still in the box is prompted for the
    # lid after 20 s (simulated time). The trial duration comes from the experiment.
    cfg = fast_config(d, lid_prompt_after_s=20.0, box_prompt_after_s=20.0)
    srv = PanelServer(d / "data", config=cfg, speed=SIM_SPEED, tank="sim-manual")
    srv.start()
    yield srv
    srv.stop()


@pytest.fixture
def page(pages):
    return pages.new()


def live_state(pg) -> dict:
    return pg.evaluate("""() => {
        const l = window.tankside.live;
        return {n: l.series.n, trial: l.trial && l.trial.id, robot: l.last && l.last.robot,
                fish: l.last && l.last.fish, phase: l.last && l.last.phase, telemetry: l.stats.telemetry,
                connection: l.connection};
    }""")


# ---------------------------------------------------------------------------------------------- tests
def test_a_whole_trial_through_the_panel(page, server, tmp_path):
    pg = page
    tag = "G-e2e 1"
    markup = "calm <b>1</b>"  # markup in data (here the notes) must show as text, never as markup
    pg.goto(server.url + "/#/fish")

    # register a fish with the keyboard: type the tag, Enter submits
    pg.get_by_label("Tag", exact=True).fill(tag)
    pg.get_by_label("Holding tank").fill("H2")
    pg.get_by_label("Notes").fill(markup)
    pg.get_by_label("Tag", exact=True).press("Enter")
    row = pg.get_by_role("row").filter(has_text=tag)
    expect(row).to_be_visible()
    expect(row).to_contain_text(markup)
    assert pg.locator("b", has_text="1").count() == 0, "a fish tag was rendered as markup"

    # the same tag again: the API's refusal shows next to the Register button, in words
    pg.get_by_label("Tag", exact=True).fill(tag)
    pg.get_by_role("button", name="Register fish").click()
    err = pg.get_by_role("alert").filter(has_text=re.compile(r"\S"))
    expect(err.first).to_be_visible()
    assert "HTTP" not in err.first.inner_text()

    # an experiment (trial duration 600 s: at speed 20 it would run 30 s; we stop it earlier)
    pg.get_by_role("navigation").get_by_role("link", name="Experiments").click()
    pg.get_by_label("Name", exact=True).fill("E2E competent vs fixed")
    pg.get_by_label("Control mode").select_option("fixed")
    pg.get_by_label("Trial duration (s)").fill("600")
    pg.get_by_role("button", name="Create experiment").click()
    expect(pg.get_by_role("heading", name="E2E competent vs fixed")).to_be_visible()

    # queue a trial for the next fish due, and start it
    pg.get_by_role("navigation").get_by_role("link", name="Queue").click()
    pg.get_by_role("button", name="Queue a trial").click()
    expect(pg.get_by_role("table").filter(has_text="Queued (1)")).to_be_visible()
    expect(pg.get_by_role("table").filter(has_text="Queued (1)").get_by_role("cell", name=tag, exact=True)).to_be_visible()
    pg.get_by_role("button", name="Start next trial").click()
    expect(pg).to_have_url(re.compile(r"#/live$"))
    trial_id = wait_for(lambda: live_state(pg)["trial"], what="the running trial on the live page")
    expect(pg.get_by_label("Robot phase")).to_have_text(re.compile("milling|approach|lead"))
    expect(pg.get_by_role("timer", name="Trial clock")).to_be_visible()

    # the poses move and the traces grow
    s0 = wait_for(lambda: (s := live_state(pg))["robot"] and s, what="telemetry")
    img0 = pg.locator("canvas.tank").evaluate("c => c.toDataURL()")
    time.sleep(1.0)
    s1 = live_state(pg)
    img1 = pg.locator("canvas.tank").evaluate("c => c.toDataURL()")
    assert s1["n"] > s0["n"], "the score series did not grow"
    assert (s1["robot"]["x_cm"], s1["robot"]["y_cm"]) != (s0["robot"]["x_cm"], s0["robot"]["y_cm"]), "the robot did not move"
    assert img1 != img0, "the tank drawing did not change"
    drawn = pg.evaluate("() => document.querySelector('.chart .u-over') !== null")
    assert drawn, "the score chart is not drawn"

    # the 3-D view is off on this service: the panel says so (tests/web/test_viewer.py opens it)
    pg.get_by_text("3D view", exact=True).click()
    expect(pg.get_by_text("The 3D view is off")).to_be_visible()

    # the door prompt waits for the experimenter: acknowledge it with its button
    door = pg.get_by_role("button", name="Door opened")
    expect(door).to_be_visible()
    door.click()
    expect(door).to_have_count(0)
    expect(pg.get_by_role("list", name="Events of the running trial")).to_contain_text("Door opened")
    t = server.api("GET", f"/api/trials/{trial_id}")
    assert any(p["kind"] == "door_opened" and p["acknowledged"] for p in t["prompts"])

    # let it run a little, then stop it
    time.sleep(1.0)
    pg.get_by_role("button", name="Stop", exact=True).click()
    pg.get_by_role("alertdialog", name="Confirm stop").get_by_role("button", name="Yes, stop the trial").click()
    # after the end the panel asks for the body size
    size = pg.get_by_label("Standard length (mm)")
    expect(size).to_be_visible()
    expect(pg.get_by_role("heading", name="No trial is running")).to_be_visible()
    size.fill("4")  # below the 5 mm the service accepts: said next to the field
    pg.get_by_role("button", name="Save body size").click()
    expect(pg.get_by_text(re.compile("between 5 and 80"))).to_be_visible()
    size.fill("21.5")
    pg.get_by_role("button", name="Save body size").click()
    expect(pg.get_by_text(re.compile(r"is 21\.5 mm long"))).to_be_visible()
    fish_id = server.api("GET", f"/api/trials/{trial_id}")["fish_id"]
    assert [b["standard_length_mm"] for b in server.api("GET", f"/api/fish/{fish_id}/body-sizes")] == [21.5]

    # the trial page: summary, recorded traces and paths, events, the track file
    pg.goto(f"{server.url}/#/trials/{trial_id}")
    expect(pg.get_by_role("heading", name=f"Trial #{trial_id}")).to_be_visible()
    expect(pg.get_by_role("heading", name=re.compile("Summary"))).to_be_visible()
    expect(pg.get_by_role("heading", name=re.compile(r"Events \(\d+\)"))).to_be_visible()
    wait_for(lambda: pg.evaluate("() => document.querySelector('.chart .u-over') !== null"), what="the trace chart")
    link = pg.get_by_role("link", name="Download the track file")
    with pg.expect_download() as dl:
        link.click()
    path = tmp_path / "track.hdf5"
    dl.value.save_as(path)
    assert path.read_bytes()[:8] == b"\x89HDF\r\n\x1a\n", "the download is not an HDF5 track file"


def test_abort_asks_for_confirmation(page, server):
    pg = page
    fish = server.api("POST", "/api/fish", {"tag": "G-e2e-abort"})
    exps = server.api("GET", "/api/experiments")
    exp = exps[0] if exps else server.api("POST", "/api/experiments", {"name": "E2E abort", "control_mode": "random"})
    trial = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
    pg.goto(server.url + "/#/live")
    expect(pg.get_by_role("heading", name="No trial is running")).to_be_visible()
    expect(pg.get_by_text(f"trial #{trial['id']}", exact=False).first).to_be_visible()
    pg.get_by_role("button", name="Start", exact=True).click()
    wait_for(lambda: live_state(pg)["trial"] == trial["id"], what="the trial to run")
    pg.get_by_role("button", name="Abort").click()
    dialog = pg.get_by_role("alertdialog", name="Confirm abort")
    expect(dialog).to_be_visible()
    pg.get_by_role("button", name="Keep running").click()  # changing one's mind keeps the trial
    expect(dialog).to_be_hidden()
    assert server.api("GET", f"/api/trials/{trial['id']}")["status"] == "running"
    pg.get_by_role("button", name="Abort").click()
    pg.get_by_role("button", name="Yes, abort the trial").click()
    expect(pg.get_by_role("heading", name="No trial is running")).to_be_visible()
    assert server.api("GET", f"/api/trials/{trial['id']}")["status"] == "aborted"
    expect(pg.get_by_label("Standard length (mm)")).to_have_count(0)  # aborted trials do not ask


def test_the_page_survives_a_service_restart(page, server):
    pg = page
    pg.goto(server.url + "/#/live")
    expect(pg.get_by_role("status")).to_have_text("Live: connected")
    server.stop()
    expect(pg.get_by_role("status")).to_contain_text("Live connection lost")
    server.start()
    expect(pg.get_by_role("status")).to_have_text("Live: connected", timeout=20_000)
    expect(pg.get_by_role("heading", name="No trial is running")).to_be_visible()
