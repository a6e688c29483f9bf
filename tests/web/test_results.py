"""The results page in headless Chromium (Playwright) against a real `tankside serve` process: reached from
the experiments page, it shows the comparison table with the paper's sentences, every figure, the
per-trial table (sortable, rows linking to their trials), and it updates by itself when one more trial
ends; no console error."""

from __future__ import annotations

import re

import pytest

from tests.support.panel_browser import chromium, expect  # skips this module without Chromium or Playwright
from tests.support.server_process import ServerProcess, fast_config

pytestmark = [pytest.mark.integration, pytest.mark.browser]


def _run_trial(c, exp_id: int) -> dict:
    t = c.queue_trial(exp_id)
    c.start(t["id"])
    return c.wait(t["id"], timeout_s=60, poll_s=0.1)


def test_results_page(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path, trial_duration_s=20.0), speed=400.0) as srv:
        c = srv.client()
        for i in range(4):
            f = c.register_fish(f"W{i}")
            c.add_body_size(f["id"], 26.0 + i)
        exp = c.create_experiment("Results E1", "fixed", trial_duration_s=20)
        done = [_run_trial(c, exp["id"]) for _ in range(3)]

        errors: list[str] = []
        with chromium() as b:
            pg = b.new_context(viewport={"width": 1366, "height": 900}).new_page()
            pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            pg.on("pageerror", lambda e: errors.append(str(e)))
            pg.set_default_timeout(15_000)
            pg.goto(srv.url + "/#/experiments")
            pg.get_by_role("link", name="Results of Results E1").click()
            expect(pg.get_by_role("heading", name="Results of Results E1")).to_be_visible()

            table = pg.get_by_role("table", name=re.compile("Mann-Whitney U"))
            expect(table).to_be_visible()
            row = table.get_by_role("row", name=re.compile("Mean follow episode"))
            expect(row).to_contain_text("N1/N2=2/1")
            expect(row.locator("code")).to_contain_text(re.compile(r"^competent: .* \[.*\], fixed: .*U=.*P=.*CLES="))
            body = pg.get_by_text(re.compile(r"^Body size \(standard length\), unpaired t-test"))
            expect(body).to_contain_text("at least 2 values per group")  # one fixed trial so far

            figures = pg.locator("figure img")
            expect(figures).to_have_count(6)
            for i in range(6):
                img = figures.nth(i)
                img.scroll_into_view_if_needed()
                pg.wait_for_function("(el) => el.complete && el.naturalWidth > 100", arg=img.element_handle())
            assert pg.get_by_role("img", name=re.compile("Avoidance score over trial time")).count() == 1

            trials = pg.get_by_role("table", name=re.compile("Analysed trials"))
            for t in done:
                expect(trials.get_by_role("link", name=f"Trial #{t['id']}")).to_be_visible()
            trials.get_by_role("button", name="Mode").click()
            expect(trials.get_by_role("columnheader", name="Mode")).to_have_attribute("aria-sort", "ascending")
            first_mode = trials.locator("tbody tr").first.locator("td").nth(2)
            expect(first_mode).to_have_text("competent")
            trials.get_by_role("button", name="Mode").click()
            expect(first_mode).to_have_text("fixed")

            # one more trial ends: the page follows without a reload
            fourth = _run_trial(c, exp["id"])
            expect(pg.get_by_role("link", name=f"Trial #{fourth['id']}")).to_be_visible(timeout=20_000)
            expect(pg.get_by_role("row", name=re.compile("Mean follow episode"))).to_contain_text("N1/N2=2/2")
            expect(body).to_contain_text("t_2 = ")

            # the fourth trial's end also asks for W3's body size: a notice above the page that takes the
            # focus; it must be in place before the click, or the page shifts under the pointer mid-click
            expect(pg.get_by_role("region", name="Body size of fish W3")).to_be_visible()
            pg.get_by_role("link", name=f"Trial #{done[0]['id']}").click()
            expect(pg.get_by_role("heading", name=f"Trial #{done[0]['id']}")).to_be_visible()

            # a pre-trial experiment from the panel: no control mode; it becomes a reference to choose
            pg.get_by_role("navigation").get_by_role("link", name="Experiments").click()
            pg.get_by_label("Kind").select_option("pretrial")
            expect(pg.get_by_label("Control mode")).to_be_hidden()
            pg.get_by_label("Name", exact=True).fill("Pre P")
            pg.get_by_role("button", name="Create experiment").click()
            expect(pg.get_by_role("article", name="Experiment Pre P")).to_contain_text("Pre-trials (competent only)")
            expect(pg.get_by_label("Reference pre-trials").locator("option", has_text="Pre P")).to_have_count(1)
            pg.get_by_role("link", name="Results of Pre P").click()
            expect(pg.get_by_text("no finished trial yet").first).to_be_visible()
        assert not errors, errors
