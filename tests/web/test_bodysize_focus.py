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
