"""The live page when the disk under the track files fills up, in headless Chromium against a real service
with tests/support/faults/full_disk.c preloaded on the data folder's tracks/: an alert says the data disk is full
and how much track waits while the trial goes on, and goes away once the disk takes the track again."""

from __future__ import annotations

import re

import pytest

from tests.support.faults import build_full_disk, full_disk_env
from tests.support.panel_browser import PanelServer, expect, wait_for
from tests.support.server_process import fast_config, unique

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def disk_server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-track-disk")
    lib = build_full_disk(d)
    tracks = d / "data" / "tracks"
    tracks.mkdir(parents=True)  # the layer resolves the folder when the service starts
    flag = d / "tracks-disk-full"
    cfg = fast_config(d, lid_prompt_after_s=3.0, box_prompt_after_s=3.0)
    srv = PanelServer(d / "data", config=cfg, speed=5.0, env=full_disk_env(lib, tracks, flag))
    srv.start()
    yield srv, flag
    flag.unlink(missing_ok=True)
    srv.stop()


def test_the_live_page_says_when_the_data_disk_is_full(disk_server, pages):
    srv, flag = disk_server
    f = srv.api("POST", "/api/fish", {"tag": unique("f"), "arrived_on": "2000-01-01"})
    e = srv.api("POST", "/api/experiments", {"name": unique("e"), "control_mode": "fixed", "trial_duration_s": 600})
    tid = srv.api("POST", f"/api/experiments/{e['id']}/trials", {"fish_id": f["id"]})["id"]
    pg = pages.new()
    pg.goto(srv.url + "/#/live")
    srv.api("POST", f"/api/trials/{tid}/start", {})
    try:
        # 600 s at 5 x real time: the trial outlasts a slow machine's page; the test aborts it at the end
        wait_for(lambda: (srv.api("GET", "/api/live").get("trial") or {}).get("id") == tid, 30,
                 "the service running the trial")
        try:
            wait_for(lambda: pg.evaluate("() => window.tankside.live.trial && window.tankside.live.trial.id") == tid,
                     60, "the live page following the trial")
        except AssertionError as err:  # say what the page and the service were doing
            page = pg.evaluate("() => ({connection: window.tankside.live.connection, stats: window.tankside.live.stats,"
                               " trial: window.tankside.live.trial})")
            raise AssertionError(f"{err}\npage: {page}\nservice /api/live trial: "
                                 f"{srv.api('GET', '/api/live').get('trial')}\nservice log:\n{srv.log_tail()}") from None
        alert = pg.locator("p.disk-warning")
        expect(alert).to_be_hidden()
        flag.touch()
        expect(alert).to_be_visible()
        expect(alert).to_have_text(re.compile(
            r"^The data disk is full \(No space left on device\): [0-9.]+ s of track waiting to be written\. "
            r"The trial goes on; the track is written as soon as the disk has room \(the trial ends if 5 min "
            r"of track are waiting\)\.$"))
        assert pg.get_by_role("alert").filter(has_text="data disk is full").count() == 1
        flag.unlink()
        expect(alert).to_be_hidden()
        assert pg.evaluate("() => window.tankside.live.trial && window.tankside.live.trial.id") == tid  # still running
    finally:
        flag.unlink(missing_ok=True)
        srv.status("POST", f"/api/trials/{tid}/abort")
