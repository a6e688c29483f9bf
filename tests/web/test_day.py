"""An experimenter's day through the panel (issue: prompts that never go stale, the live page at tablet
width, stop, abort, notes, body sizes, fish, experiments, the queue, the trial page, a crash of the
service). Real `tankside serve` processes (simulated tank at high speed), headless Chromium through
Playwright; two people are two browser contexts. The tests run in this order and share the service; the
last one kills and restarts it.
"""

from __future__ import annotations

import re
import time

import pytest

from controller.experimenter import PROMPTS, PROMPTS_DONE
from tests.support.panel_browser import PanelServer, box, expect, in_viewport, live_trial_id, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser, pytest.mark.slow]
SPEED = 20.0
LENGTH_MESSAGE = "Standard length: enter the length in millimetres between 5 and 80"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-day")
    # the door prompt after 40 s (2 s of wall time: long enough to see its countdown), the lid 20 s
    # after the door opened; the trials last 600 s of trial time (30 s of wall time) unless ended
    cfg = fast_config(d, acclimatisation_s=40.0, lid_prompt_after_s=20.0, box_prompt_after_s=20.0)
    srv = PanelServer(d / "data", config=cfg, speed=SPEED, tank="sim-manual", viewer=True)
    srv.start()
    yield srv
    srv.stop()


@pytest.fixture(autouse=True)
def no_trial_left_running(server):
    """Each test starts with no trial running, whatever the one before left (a failed test too)."""
    for t in server.api("GET", "/api/trials?status=running"):
        server.status("POST", f"/api/trials/{t['id']}/abort")
    yield


_experiment: dict = {}


def experiment(server) -> dict:
    if "id" not in _experiment:
        _experiment.update(server.api("POST", "/api/experiments", {"name": unique("Day"), "control_mode": "fixed", "trial_duration_s": 600}))
    return _experiment


def queued_trial(server, tag: str | None = None) -> dict:
    fish = server.api("POST", "/api/fish", {"tag": tag or unique("G"), "arrived_on": "2026-12-01"})
    return server.api("POST", f"/api/experiments/{experiment(server)['id']}/trials", {"fish_id": fish["id"]})


def running_trial(server, tag: str | None = None) -> dict:
    t = queued_trial(server, tag)
    return server.api("POST", f"/api/trials/{t['id']}/start")


def end_quietly(server, trial_id: int) -> None:
    """Abort a trial left running by a test (aborted trials ask for no body size)."""
    if server.api("GET", f"/api/trials/{trial_id}")["status"] == "running":
        server.api("POST", f"/api/trials/{trial_id}/abort")


def pending(server) -> list[str]:
    return [p["kind"] for p in server.api("GET", "/api/live")["pending_prompts"]]


def until_the_trial_clock_runs(server, trial_id: int) -> None:
    """Answer every prompt (door, lid, box) until the fish has left the box and the trial clock runs."""
    def running() -> bool:
        for kind in pending(server):
            server.status("POST", f"/api/trials/{trial_id}/events", {"type": kind})
        return (server.api("GET", "/api/live")["last"] or {}).get("trial_time_s") is not None
    wait_for(running, 40, "the trial clock to start")


# ------------------------------------------------------------------------------ layout and keyboard
def test_live_page_at_tablet_width_keeps_the_controls_and_prompts_beside_the_tank(server, pages):
    pg = pages.new(900, 650)
    pg.goto(server.url + "/#/live")
    expect(pg.get_by_role("heading", name="No trial is running")).to_be_visible()
    queued_trial(server, unique("G-006"))
    for _ in range(20):  # through the header (the skip link, the pages, the tools) into the page
        pg.keyboard.press("Tab")
        if pg.evaluate("() => Boolean(document.activeElement.closest('main'))"):
            break
    # the page's first stop is Start, not the 3D view
    expect(pg.get_by_role("button", name="Start", exact=True)).to_be_focused()
    pg.get_by_role("button", name="Start", exact=True).click()
    door = pg.get_by_role("button", name="Door opened")
    expect(door).to_be_visible(timeout=20_000)
    canvas = pg.locator("canvas.tank")
    stop = pg.get_by_role("button", name="Stop", exact=True)
    for el in (pg.get_by_role("button", name="Start", exact=True), stop, pg.get_by_role("button", name="Abort"), door,
               pg.get_by_role("timer", name="Trial clock")):
        assert in_viewport(el, 900, 650), f"{el} is outside the 900 x 650 viewport: {box(el)}"
    c, s = box(canvas), box(stop)
    assert c["x"] + c["width"] <= s["x"] and c["y"] < s["y"] + s["height"], "the controls are not beside the tank"
    assert c["y"] + 100 < 650 and c["width"] > 400, f"the tank is too small or below the fold: {c}"

    # the legend's symbols are drawn by the tank's own code: the target is a crosshair (green arms)
    green = pg.evaluate("""() => {
        const item = [...document.querySelectorAll('.legend-item')].find((e) => e.textContent.includes('robot target'));
        const c = item.querySelector('canvas'), d = window.devicePixelRatio || 1;
        const px = c.getContext('2d').getImageData(Math.round((c.width / d / 2 - 8) * d), Math.round(c.height / 2), 1, 1).data;
        return [px[0], px[1], px[2], px[3]];
    }""")
    assert green[3] > 100 and green[1] > green[0] + 40, f"the legend's target is not the drawn crosshair: {green}"

    # tags do not wrap at 900 px
    pg.goto(server.url + "/#/queue")
    cell = pg.locator("td.tag").filter(has_text="G-006").first
    expect(cell).to_be_visible()
    lines = cell.evaluate("e => { const r = document.createRange(); r.selectNodeContents(e); return new Set([...r.getClientRects()].map((x) => Math.round(x.top))).size; }")
    assert lines == 1, "the fish tag wraps"

    # at 1366 x 768 the tank and the side column fill the width: no wide gap beside the tank
    wide = pages.new(1366, 768)
    wide.goto(server.url + "/#/live")
    expect(wide.get_by_role("button", name="Door opened")).to_be_visible()
    c = box(wide.locator("canvas.tank"))
    side = box(wide.locator(".side-col"))
    assert side["x"] - (c["x"] + c["width"]) < 30 and side["x"] + side["width"] > 1366 - 60, (c, side)
    assert in_viewport(wide.get_by_role("button", name="Door opened"), 1366, 768)
    end_quietly(server, live_trial_id(wide))


# ------------------------------------------------------------------------------ prompts on every page
def test_a_prompt_vanishes_from_every_page_when_answered_and_shows_on_every_page(server, pages):
    a, b, other = pages.new(), pages.new(), pages.new()
    a.goto(server.url + "/#/live")
    b.goto(server.url + "/#/live")
    other.goto(server.url + "/#/fish")  # someone on another page: a banner
    expect(other.get_by_role("heading", name="Fish", exact=True, level=1)).to_be_visible()
    trial = running_trial(server)
    banner = other.get_by_role("region", name="Prompts for the experimenter")
    # (the countdown before the door prompt falls due is checked in tests/web/test_vocabulary_panel.py, whose
    # door prompt comes 30 s of wall time after the start: here it comes after 3 s, and under load the pages
    # got the trial after the prompt was due, so the countdown had come and gone before the check)
    for pg in (a, b, other):
        expect(pg.get_by_role("button", name="Door opened")).to_be_visible(timeout=20_000)
    assert other.evaluate("() => window.tankside.chimes || 0") >= 1, "no chime when the prompt fell due"
    mute = banner.get_by_role("button", name=re.compile("Sound"))
    expect(mute).to_have_attribute("aria-pressed", "true")
    mute.click()
    expect(mute).to_have_attribute("aria-pressed", "false")
    expect(mute).to_have_text("Sound off")

    a.get_by_role("button", name="Door opened").click()
    # gone everywhere, without a reload, and nobody is left with a button that gives an error
    for pg in (a, b, other):
        expect(pg.get_by_role("button", name="Door opened")).to_have_count(0, timeout=5_000)
    assert "door_opened" not in pending(server)
    # b's list is what the service still asks, no more: "No prompt waiting", or the lid (and box) prompts,
    # which fall due 1 s of wall time after the door, so on a loaded machine they may be there already
    prompts_b = b.get_by_role("list", name="Prompts")
    expect(prompts_b).not_to_contain_text(PROMPTS["door_opened"])

    def b_shows_what_is_pending() -> bool:
        asked = pending(server)
        if not asked:
            return "No prompt waiting" in prompts_b.inner_text()
        return prompts_b.get_by_role("button").all_inner_texts() == [PROMPTS_DONE[k] for k in asked]
    wait_for(b_shows_what_is_pending, 10, "the second page to show exactly the prompts still pending")
    # the banner answers prompts too: the lid prompt, from the fish page (if the fish is still in the box)
    lid_button = other.get_by_role("button", name="Lid removed")
    try:
        lid_button.wait_for(timeout=2_500)
    except Exception:  # noqa: BLE001 - the simulated fish left the box first: no lid prompt
        pass
    else:
        lid_button.click()
        expect(lid_button).to_have_count(0, timeout=5_000)
        expect(a.get_by_role("button", name="Lid removed")).to_have_count(0, timeout=5_000)
    end_quietly(server, trial["id"])


def test_the_simulated_experimenters_answer_removes_the_prompt(tmp_path, pages):
    cfg = fast_config(tmp_path, acclimatisation_s=4.0, experimenter_reaction_s=20.0)
    with PanelServer(tmp_path / "data", config=cfg, speed=SPEED, tank="sim") as sim:
        pg = pages.new()
        pg.goto(sim.url + "/#/live")
        fish = sim.api("POST", "/api/fish", {"tag": "S-1"})
        exp = sim.api("POST", "/api/experiments", {"name": "sim", "control_mode": "fixed", "trial_duration_s": 600})
        trial = sim.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": fish["id"]})
        sim.api("POST", f"/api/trials/{trial['id']}/start")
        prompts = pg.get_by_role("list", name="Prompts")
        expect(prompts).to_contain_text("Open the door of the start box", timeout=20_000)
        events = pg.get_by_role("list", name="Events of the running trial")
        expect(events).to_contain_text("done Door opened", timeout=20_000)  # the simulated experimenter opened it
        expect(prompts).to_contain_text("No prompt waiting")
        expect(prompts).not_to_contain_text("Open the door")
        sim.api("POST", f"/api/trials/{trial['id']}/abort")


# ------------------------------------------------------------------------------ notes, stop, time, after the trial
def test_a_note_shows_at_once_on_every_open_page(server, pages):
    a, b = pages.new(), pages.new()
    for pg in (a, b):
        pg.goto(server.url + "/#/live")
    trial = running_trial(server)
    wait_for(lambda: live_trial_id(a) == trial["id"] and live_trial_id(b) == trial["id"], what="both pages see the trial")
    a.get_by_label("Note", exact=True).fill("fish calm, <i>no</i> markup")
    a.get_by_role("button", name="Add note").click()
    for pg in (a, b):
        expect(pg.get_by_role("list", name="Events of the running trial")).to_contain_text("fish calm, <i>no</i> markup", timeout=5_000)
    expect(a.get_by_label("Note", exact=True)).to_have_value("")
    end_quietly(server, trial["id"])


def test_stop_asks_first_and_the_ended_trial_stays_on_the_live_page(server, pages):
    pg = pages.new()
    pg.goto(server.url + "/#/live")
    trial = running_trial(server)
    until_the_trial_clock_runs(server, trial["id"])
    # one time axis, labelled: the trial clock and the time since the fish was placed side by side;
    # events name both once the trial clock runs
    clock = pg.get_by_role("timer", name="Trial clock")
    expect(clock).to_have_text(re.compile(r"Trial time \d+:\d\d / 10:00"), timeout=20_000)
    expect(pg.get_by_text(re.compile(r"since the fish was placed \d+\.\d s"))).to_be_visible()
    events = pg.get_by_role("list", name="Events of the running trial")
    expect(events).to_contain_text(re.compile(r"\d+\.\d s · trial 0:00 stage trial"))

    # Stop (and Enter on it) asks first; the safe answer has the focus
    stop = pg.get_by_role("button", name="Stop", exact=True)
    stop.focus()
    pg.keyboard.press("Enter")
    dialog = pg.get_by_role("alertdialog", name="Confirm stop")
    expect(dialog).to_be_visible()
    expect(dialog.get_by_role("button", name="Keep running")).to_be_focused()
    assert server.api("GET", f"/api/trials/{trial['id']}")["status"] == "running"
    pg.keyboard.press("Enter")  # Enter again: "Keep running"
    expect(dialog).to_be_hidden()
    assert server.api("GET", f"/api/trials/{trial['id']}")["status"] == "running"
    stop.click()
    dialog.get_by_role("button", name="Yes, stop the trial").click()

    # the ended trial: its key figures and a link, until the next starts
    last = pg.get_by_role("region", name="The last trial")
    expect(last).to_contain_text(f"Trial #{trial['id']} ended: stopped")
    expect(last).to_contain_text("Total following")
    expect(last).to_contain_text("Approach phases")
    expect(pg.get_by_role("heading", name=f"Scores of trial #{trial['id']} (ended, stopped)")).to_be_visible()
    expect(pg.get_by_role("list", name="Events of the last trial")).to_contain_text("stopped by the experimenter")
    last.get_by_role("link", name=re.compile(f"Open the page of trial #{trial['id']}")).click()
    expect(pg).to_have_url(re.compile(f"#/trials/{trial['id']}$"))

    # body size with a decimal comma, and the message for letters
    size = pg.get_by_label("Standard length (mm)")
    size.fill("abc")
    pg.get_by_role("button", name="Save body size").click()
    expect(pg.get_by_text(LENGTH_MESSAGE)).to_be_visible()
    size.fill("21,5")
    pg.get_by_role("button", name="Save body size").click()
    expect(pg.get_by_text(re.compile(r"is 21\.5 mm long \(measured "))).to_be_visible()
    sizes = server.api("GET", f"/api/fish/{trial['fish_id']}/body-sizes")
    assert [s["standard_length_mm"] for s in sizes] == [21.5]


# ------------------------------------------------------------------------------ fish and experiments
def test_fish_registry_tags_dates_sex_and_kept_fields(server, pages):
    pg = pages.new()
    pg.goto(server.url + "/#/fish")
    tag = unique("R")
    pg.get_by_label("Tag", exact=True).fill(tag.upper())
    pg.get_by_label("Holding tank").fill("H7")
    pg.get_by_label("Sex").select_option("unknown")
    pg.get_by_role("button", name="Register fish").click()
    row = pg.get_by_role("row").filter(has_text=tag.upper())
    expect(row).to_contain_text("unknown")
    # holding tank carries over to the next registration, and the page says so
    expect(pg.get_by_text(re.compile("Kept for the next fish: holding tank H7"))).to_be_visible()
    # the same tag in other letters is the same fish
    pg.get_by_label("Tag", exact=True).fill(tag.lower())
    pg.get_by_role("button", name="Register fish").click()
    expect(pg.get_by_role("alert").filter(has_text="regardless of case")).to_be_visible()
    # an arrival in the future is refused
    pg.get_by_label("Tag", exact=True).fill(unique("F"))
    pg.get_by_label("Arrived on").evaluate("e => { e.removeAttribute('max'); e.value = '2099-01-01'; }")
    pg.get_by_role("button", name="Register fish").click()
    expect(pg.get_by_role("alert").filter(has_text="is in the future")).to_be_visible()
    # a body size with a comma on the fish page: the same message for letters, the dates shown
    pg.get_by_role("button", name=f"Add body size of fish {tag.upper()}").click()
    size = pg.get_by_label("Standard length (mm)")
    size.fill("x")
    pg.get_by_role("button", name="Save body size").click()
    expect(pg.get_by_text(LENGTH_MESSAGE)).to_be_visible()
    size.fill("19,5")
    pg.get_by_role("button", name="Save body size").click()
    expect(pg.get_by_role("row").filter(has_text=tag.upper())).to_contain_text(re.compile(r"19\.5 \(\d"))


def test_experiments_can_be_renamed_archived_and_deleted(server, pages):
    pg = pages.new()
    pg.goto(server.url + "/#/experiments")
    name = unique("Mistake")
    pg.get_by_label("Name", exact=True).fill(name)
    pg.get_by_label("Trial duration (s)").fill("12.5")
    pg.get_by_role("button", name="Create experiment").click()
    expect(pg.get_by_text(re.compile("A trial of 12.5 s is very short"))).to_be_visible()
    assert not [e for e in server.api("GET", "/api/experiments") if e["name"] == name], "created without asking"
    pg.get_by_role("button", name="Create anyway").click()
    card = pg.get_by_role("article", name=f"Experiment {name}")
    expect(card).to_be_visible()
    card.get_by_role("button", name=f"Rename {name}").click()
    pg.get_by_label("New name").fill(name + " renamed")
    pg.get_by_role("button", name="Save name").click()
    card = pg.get_by_role("article", name=f"Experiment {name} renamed")
    card.get_by_role("button", name=f"Archive {name} renamed").click()
    expect(pg.get_by_text(re.compile(r"Archived experiments \(\d+\)"))).to_be_visible()
    pg.get_by_text(re.compile(r"Archived experiments")).click()
    card = pg.get_by_role("article", name=f"Experiment {name} renamed")
    expect(card).to_contain_text("(archived)")
    pg.once("dialog", lambda d: d.accept())
    card.get_by_role("button", name=f"Delete {name} renamed").click()
    expect(card).to_have_count(0)
    assert not [e for e in server.api("GET", "/api/experiments") if e["name"].startswith(name)]

    # every fish has a trial: the queue says so in words (no API path)
    exp = server.api("POST", "/api/experiments", {"name": unique("Full"), "control_mode": "random"})
    for f in server.api("GET", "/api/fish?due=true"):
        server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": f["id"]})
    pg.goto(server.url + "/#/queue")
    section = pg.get_by_role("region", name=f"Experiment {exp['name']}")
    section.get_by_role("button", name="Queue a trial").click()
    err = section.get_by_role("alert").filter(has_text="has a trial already")
    expect(err).to_be_visible()
    assert "/api" not in err.inner_text()
    for t in server.api("GET", f"/api/experiments/{exp['id']}/trials"):
        server.api("POST", f"/api/trials/{t['id']}/abort")  # frees the fish for the next tests
    server.api("PATCH", f"/api/experiments/{exp['id']}", {"archived": True})


# ------------------------------------------------------------------------------ the queue
def test_queue_move_remove_requeue_and_a_batch_of_chosen_fish(server, pages):
    pg = pages.new()
    tags = [unique("Q") for _ in range(4)]
    fish = [server.api("POST", "/api/fish", {"tag": t, "arrived_on": "2026-12-02"}) for t in tags]
    exp = server.api("POST", "/api/experiments", {"name": unique("Queue"), "control_mode": "fixed", "trial_duration_s": 20})
    pg.goto(server.url + "/#/queue")
    section = pg.get_by_role("region", name=f"Experiment {exp['name']}")
    # a batch of the fish ticked (the 3rd and 1st), not the next ones due
    section.get_by_label(tags[2]).check()
    section.get_by_label(tags[0]).check()
    section.get_by_role("button", name="Queue a batch").click()
    queued = section.get_by_role("table").filter(has_text="Queued (2)")
    expect(queued).to_be_visible()
    order = lambda: [t["fish_tag"] for t in server.api("GET", f"/api/trials?status=queued&experiment_id={exp['id']}")]
    assert order() == [tags[0], tags[2]]  # in queue order (ticked order on the page is the list's)
    section.get_by_role("button", name=re.compile(rf"Move trial #\d+ \({tags[2]}\) up")).click()
    expect(queued.get_by_role("row").nth(1)).to_contain_text(tags[2])
    assert order() == [tags[2], tags[0]]
    # remove one: its fish is due again
    pg.once("dialog", lambda d: d.accept())
    section.get_by_role("button", name=re.compile(rf"Remove trial #\d+ \({tags[0]}\)")).click()
    expect(section.get_by_role("table").filter(has_text="Queued (1)")).to_be_visible()
    assert tags[0] in [f["tag"] for f in server.api("GET", "/api/fish?due=true")]
    # a trial that started and was aborted: its fish can be queued again from the finished table
    t = server.api("GET", f"/api/trials?status=queued&experiment_id={exp['id']}")[0]
    server.api("POST", f"/api/trials/{t['id']}/start")
    server.api("POST", f"/api/trials/{t['id']}/abort")
    finished = section.get_by_role("table").filter(has_text="Finished")
    requeue = finished.get_by_role("button", name=f"Re-queue fish {tags[2]} (trial #{t['id']} was aborted)")
    expect(requeue).to_be_visible()
    requeue.click()
    expect(section.get_by_role("table").filter(has_text="Queued (1)")).to_contain_text(tags[2])
    # trial links say which trial
    expect(finished.get_by_role("link", name=f"Trial #{t['id']}, fish {tags[2]}, {t['mode']}")).to_have_text(f"#{t['id']} {tags[2]}")
    expect(section.get_by_text(re.compile(r"fish left \(never tested, not queued\): \d+ of \d+"))).to_be_visible()
    for q in server.api("GET", f"/api/trials?status=queued&experiment_id={exp['id']}"):
        server.api("POST", f"/api/trials/{q['id']}/abort")
    del fish


# ------------------------------------------------------------------------------ the trial page
def test_trial_page_names_paths_by_time_session_fields_and_notes_after_the_fact(server, pages):
    pg = pages.new()
    trial = running_trial(server, unique("T"))
    until_the_trial_clock_runs(server, trial["id"])
    time.sleep(1.5)  # 30 s of trial: a path to colour
    server.api("POST", f"/api/trials/{trial['id']}/stop")
    pg.goto(f"{server.url}/#/trials/{trial['id']}")
    heading = pg.get_by_role("heading", level=1)
    expect(heading).to_have_text(f"Trial #{trial['id']} · {trial['fish_tag']} · {trial['mode']}")
    expect(pg.get_by_role("link", name=experiment(server)["name"])).to_be_visible()
    summary = pg.get_by_role("region", name="Summary")
    expect(summary.get_by_role("row", name=f"Fish {trial['fish_tag']}")).to_be_visible()
    expect(summary).not_to_contain_text("fish_1")
    # the whole paths coloured by time: several shades of the fish's orange, not one colour
    expect(pg.get_by_label("Replay time (s since the fish was placed)")).to_be_visible()
    pg.get_by_label("Draw").select_option("all")
    shades = pg.evaluate("""() => {
        const c = document.querySelector('canvas.tank'); const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        const seen = new Set();
        for (let i = 0; i < d.length; i += 4) {
          const [r, g, b, a] = [d[i], d[i + 1], d[i + 2], d[i + 3]];
          if (a > 200 && r > g + 30 && g > b + 20) seen.add(Math.round((r + g + b) / 30));
        }
        return seen.size;
    }""")
    assert shades >= 4, f"the fish's path is drawn in {shades} shade(s), not coloured by time"
    # session fields, after the fact
    pg.get_by_role("textbox", name="experimenter").fill("A. Person")
    pg.get_by_label("water temperature (°C)").fill("25.5")
    pg.get_by_role("button", name="Save session fields").click()
    expect(pg.get_by_text("Saved.")).to_be_visible()
    assert server.api("GET", f"/api/trials/{trial['id']}")["session"] == {"experimenter": "A. Person", "water temperature": 25.5}
    # a note after the trial
    pg.get_by_label("Note", exact=True).fill("water changed afterwards")
    pg.get_by_role("button", name="Add note").click()
    expect(pg.get_by_role("region", name="Events")).to_contain_text("water changed afterwards")
    # what it ran with
    params = pg.get_by_role("region", name="Parameters")
    expect(params).to_contain_text("Software version")
    expect(params).to_contain_text("sim-manual")
    pg.get_by_text("Configuration", exact=True).click()
    expect(params.locator("pre")).to_contain_text('"trial_duration_s": 600')
    pg.get_by_role("button", name="Later").click()


def test_the_3d_view_has_room_when_embedded(server, pages):
    pg = pages.new(1366, 768)
    pg.goto(server.url + "/#/live")
    pg.get_by_text("3D view", exact=True).click()
    frame = pg.get_by_title("3D view of the tank (viser)")
    expect(frame).to_be_visible()
    b = box(frame)
    assert b["height"] >= 600 and b["width"] >= 580, f"the embedded 3D view is small: {b}"
    expect(pg.get_by_role("link", name="Open the 3D view in its own tab")).to_be_visible()


# ------------------------------------------------------------------------------ a crash of the service
def test_an_interrupted_trial_after_the_service_was_killed(server, pages):
    pg = pages.new()
    trial = running_trial(server, unique("K"))
    pg.goto(server.url + "/#/live")
    wait_for(lambda: live_trial_id(pg) == trial["id"], what="the running trial on the page")
    time.sleep(1.5)  # some track on disk (flushed every second)
    server.kill()
    expect(pg.locator("#connection")).to_contain_text("Live connection lost")
    pg.get_by_label("Note", exact=True).fill("while it was down")
    pg.get_by_role("button", name="Add note").click()
    expect(pg.get_by_text(re.compile("Cannot reach the Tankside service"))).to_be_visible()
    server.start()
    expect(pg.locator("#connection")).to_have_text("Live: connected", timeout=20_000)
    # the error that is no longer true is gone once the badge is green
    expect(pg.get_by_text(re.compile("Cannot reach the Tankside service"))).to_have_count(0)
    pg.reload()
    last = pg.get_by_role("region", name="The last trial")
    expect(last).to_contain_text(f"Trial #{trial['id']} ended: interrupted")
    expect(last).to_contain_text("The trial was interrupted")
    expect(pg.get_by_role("region", name=f"Body size of fish {trial['fish_tag']}")).to_be_visible()
    pg.goto(f"{server.url}/#/trials/{trial['id']}")
    summary = pg.get_by_role("region", name="Summary")
    expect(summary.get_by_role("row", name=re.compile(r"^Status"))).to_contain_text("interrupted")
    expect(summary).not_to_contain_text("aborted")
