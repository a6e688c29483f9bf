"""A page open through a crash of the service tells the truth after the restart (web/live.js "reconnected"):
the queue page, open while a trial runs, SIGKILL of `tankside serve`, the service started again on the same
port; without a reload the page shows the trial as interrupted, counts what the results count and asks for
the fish's body size, as a fresh page does."""

from __future__ import annotations

import pytest

from tests.support.panel_browser import chromium, expect, wait_for  # skips without Chromium or Playwright
from tests.support.server_process import ServerProcess, fast_config

pytestmark = [pytest.mark.integration, pytest.mark.browser]


def test_a_page_open_through_a_sigkill_and_restart_shows_the_interrupted_trial(tmp_path):
    srv = ServerProcess(tmp_path / "data", config=fast_config(tmp_path, trial_duration_s=600.0), speed=20.0)
    srv.start()
    try:
        with srv.client() as c:
            fish = c.register_fish("R1", arrived_on="2026-12-01")
            exp = c.create_experiment("Recovery", "fixed", trial_duration_s=600)
            t = c.queue_trial(exp["id"], fish["id"])
            with chromium() as b:
                pg = b.new_context(viewport={"width": 1366, "height": 900}).new_page()
                pg.set_default_timeout(30_000)
                pg.goto(srv.url + "/#/queue")
                expect(pg.locator("#connection")).to_have_text("Live: connected")
                c.start(t["id"])
                section = pg.get_by_role("region", name="Experiment Recovery")
                running = section.get_by_role("table").filter(has_text="Running (1)")
                expect(running).to_contain_text("running")
                wait_for(lambda: ((c.live()["last"] or {}).get("trial_time_s") or 0) > 2, 30, "the trial stage")
                srv.kill()  # SIGKILL: no shutdown code runs
                expect(pg.locator("#connection")).not_to_have_text("Live: connected", timeout=15_000)
                srv.start()
                expect(pg.locator("#connection")).to_have_text("Live: connected", timeout=30_000)
                # no reload: the page fetches again on the reconnect
                finished = section.get_by_role("table").filter(has_text="Finished (1)")
                expect(finished).to_contain_text("interrupted", timeout=10_000)
                expect(section.get_by_text("Running: none.")).to_be_visible()
                expect(pg.get_by_role("region", name="Body size of fish R1")).to_be_visible(timeout=10_000)
                # progress counts what the results analyse (interrupted trials are not, by default)
                assert c.experiment(exp["id"])["analysed"] == {"competent": 0, "fixed": 0}
                expect(section.get_by_text("competent: 0 analysed of 1")).to_be_visible()
    finally:
        srv.kill()
