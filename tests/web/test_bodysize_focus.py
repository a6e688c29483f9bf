"""The body-size notice after a trial (web/bodysize.js) in headless Chromium against a real `tankside serve`
process: it takes the focus when the experimenter is typing nowhere else, and leaves it (and every keystroke)
in a note being typed when the trial ends."""

from __future__ import annotations

import pytest

from tests.support.panel_browser import chromium, expect, live_trial_id, wait_for  # skips without Chromium or Playwright
from tests.support.server_process import ServerProcess, fast_config

pytestmark = [pytest.mark.integration, pytest.mark.browser]


def test_the_body_size_notice_does_not_take_the_focus_from_a_note_being_typed(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path, trial_duration_s=600.0), speed=1.0) as srv:
        c = srv.client()
        fish = [c.register_fish(tag) for tag in ("N1", "N2")]
        exp = c.create_experiment("Focus", "fixed", trial_duration_s=600)
        with chromium() as b:
            pg = b.new_context(viewport={"width": 1366, "height": 900}).new_page()
            pg.set_default_timeout(15_000)
            pg.goto(srv.url + "/#/live")

            first = c.queue_trial(exp["id"], fish[0]["id"])
            c.start(first["id"])
            wait_for(lambda: live_trial_id(pg) == first["id"], what="the running trial on the page")
            note = pg.get_by_label("Note", exact=True)
            note.click()
            pg.keyboard.type("fish hid behind")
            c.stop(first["id"])
            expect(pg.get_by_role("region", name="Body size of fish N1")).to_be_visible()
            expect(note).to_be_focused()
            pg.keyboard.type(" the box")  # the keystrokes go on into the note, none into the length field
            expect(note).to_have_value("fish hid behind the box")
            expect(pg.locator(f"#bs-{first['id']}")).to_have_value("")

            # typing nowhere: the next trial's notice takes the focus
            pg.evaluate("() => document.activeElement && document.activeElement.blur()")
            second = c.queue_trial(exp["id"], fish[1]["id"])
            c.start(second["id"])
            wait_for(lambda: live_trial_id(pg) == second["id"], what="the second trial on the page")
            c.stop(second["id"])
            expect(pg.get_by_role("region", name="Body size of fish N2")).to_be_visible()
            expect(pg.locator(f"#bs-{second['id']}")).to_be_focused()


AREAS = ("a.skip", "header.top", "#prompt-banner", "#notices", "main", "footer")


def focused_area(pg) -> int | None:
    return pg.evaluate("""(areas) => { const e = document.activeElement;
        if (!e || e === document.body) return null;
        const k = areas.findIndex((s) => e.matches(s) || e.closest(s)); return k < 0 ? null : k; }""", list(AREAS))


def test_tab_goes_through_the_header_then_the_body_size_field_then_the_page(tmp_path):
    """Tab from the top of a page: the skip link, the header's links, the body-size field of the notices,
    then the page's own controls (before: the page first, the header and the notice after it)."""
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path, trial_duration_s=600.0), speed=5.0) as srv:
        c = srv.client()
        fish = c.register_fish("T1")
        exp = c.create_experiment("Tabs", "fixed", trial_duration_s=600)
        t = c.queue_trial(exp["id"], fish["id"])
        c.start(t["id"])
        wait_for(lambda: c.trial(t["id"])["status"] == "running", what="the trial to run")
        c.stop(t["id"])
        with chromium() as b:
            pg = b.new_context(viewport={"width": 1366, "height": 900}).new_page()
            pg.set_default_timeout(15_000)
            pg.goto(srv.url + "/#/fish")
            expect(pg.get_by_role("region", name="Body size of fish T1")).to_be_visible()
            expect(pg.get_by_role("heading", name="Fish", exact=True, level=1)).to_be_visible()
            pg.evaluate("() => document.activeElement && document.activeElement.blur()")
            seen, ids = [], []
            for _ in range(30):
                pg.keyboard.press("Tab")
                k = focused_area(pg)
                ids.append(pg.evaluate("() => document.activeElement.id || document.activeElement.textContent.trim().slice(0, 20)"))
                seen.append(k)
                if k == AREAS.index("main"):
                    break
            assert seen[0] == 0, ids  # the skip link first
            order = [k for k in seen if k is not None]
            assert order == sorted(order), f"Tab went back up the page: {list(zip(ids, seen))}"
            assert AREAS.index("header.top") in order and AREAS.index("main") in order, ids
            assert f"bs-{t['id']}" in ids, ids  # the body-size field, before the page
            assert ids.index(f"bs-{t['id']}") < seen.index(AREAS.index("main"))
            # and a route change keeps that order: the focus is not moved into the page
            pg.get_by_role("link", name="Queue").click()
            pg.keyboard.press("Tab")
            assert focused_area(pg) == AREAS.index("header.top"), "after the Queue link comes the next link"
