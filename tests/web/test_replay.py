"""Replay of a finished trial on its page: scrubbing to a time draws the fish where the track file has it
at that time (the canvas's own pixels, against the HDF5 file read here), the chart's cursor follows, play
and pause move the time, jumping to an event goes to its time. Also the finished-trials table's key
figures and sorting. A real service (simulated tank, high speed) and headless Chromium.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from controller.tracks import read_track
from tests.support import http
from tests.support.panel_browser import PanelServer, expect, wait_for
from tests.support.server_process import fast_config

pytestmark = [pytest.mark.integration, pytest.mark.browser]
FISH_RGB = (230, 126, 34)  # the fish's colour (web/tank.js)


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-replay")
    cfg = fast_config(d, trial_duration_s=30.0)
    with PanelServer(d / "data", config=cfg, speed=60.0, tank="sim") as srv:
        yield srv


@pytest.fixture(scope="module")
def finished(server, tmp_path_factory):
    """Two completed trials of one experiment, and the first one's track file."""
    exp = server.api("POST", "/api/experiments", {"name": "replay", "control_mode": "fixed", "trial_duration_s": 30})
    trials = []
    for tag in ("R-1", "R-2"):
        f = server.api("POST", "/api/fish", {"tag": tag})
        t = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": f["id"]})
        server.api("POST", f"/api/trials/{t['id']}/start")
        trials.append(wait_for(lambda: (x := server.api("GET", f"/api/trials/{t['id']}"))["status"] == "completed" and x,
                               120, f"trial {t['id']} to complete"))
    paths = []
    for t in trials:
        p = tmp_path_factory.mktemp("track") / f"trial-{t['id']}.hdf5"
        p.write_bytes(http.get(f"{server.url}/api/trials/{t['id']}/track", timeout=20).content)
        paths.append(p)
    return exp, trials, paths[0], paths


def scrub(pg, t_s: float) -> None:
    """Move the slider to t_s as a hand would (its value, then the input event)."""
    pg.get_by_label("Replay time (s since the fish was placed)").evaluate(
        "(e, t) => { e.value = String(t); e.dispatchEvent(new Event('input', {bubbles: true})); }", t_s)


def test_scrubbing_draws_the_fish_where_the_track_has_it(server, finished, pages):
    _exp, trials, path, paths = finished
    # a moment of a trial where the fish is clear of the replica, the walls and the box (a fish that
    # follows the replica all along gives none: then the other trial)
    for trial, p in zip(trials, paths):
        track = read_track(p)
        fish = np.asarray(track.fish[0].positions, dtype=float)
        robot = np.asarray(track.robot.positions, dtype=float)
        dt = 1.0 / track.frequency_hz
        trial_time = np.asarray(track.tankside["trial_time_s"], dtype=float)  # NaN before the trial clock
        frames = [i for i in range(0, len(fish), 5)
                  if np.isfinite(trial_time[i]) and np.all(np.isfinite(fish[i])) and np.all(np.isfinite(robot[i]))
                  and np.hypot(*(fish[i] - robot[i])) > 5 and np.all(np.abs(fish[i]) < 45) and fish[i][0] + fish[i][1] > -70]
        if frames:
            break
    assert frames, "no frame with the fish clear of the replica in either trial"
    frame = frames[len(frames) // 2]
    t_s = frame * dt

    pg = pages.new()
    pg.goto(f"{server.url}/#/trials/{trial['id']}")
    expect(pg.get_by_label("Replay time (s since the fish was placed)")).to_be_visible()
    scrub(pg, t_s)
    drawn = pg.evaluate("() => window.tankside.replay.drawn")
    assert drawn["t_s"] == pytest.approx(t_s, abs=1e-6)
    assert drawn["fish"] == pytest.approx(list(fish[frame]), abs=0.01), "the replay's fish is not the track's"
    # the canvas shows the fish there: the pixel at the track's position (the view's own transform) is fish-orange
    rgb = pg.evaluate("""([x, y]) => {
        const v = window.tankside.replay.tank, c = v.canvas, d = window.devicePixelRatio || 1;
        const px = c.getContext('2d').getImageData(Math.round(v.px(x) * d), Math.round(v.py(y) * d), 1, 1).data;
        return [px[0], px[1], px[2]];
    }""", [float(fish[frame][0]), float(fish[frame][1])])
    assert all(abs(a - b) <= 12 for a, b in zip(rgb, FISH_RGB)), f"no fish drawn at the track's position: {rgb}"
    # ... and not where the fish was 10 s earlier (the drawing moves with the slider)
    earlier = max(0, frame - int(10 / dt))
    if np.hypot(*(fish[earlier] - fish[frame])) > 5:
        scrub(pg, earlier * dt)
        assert pg.evaluate("() => window.tankside.replay.drawn")["fish"] == pytest.approx(list(fish[earlier]), abs=0.01)
    # back to the moment (the fish out of the box: the trial clock runs): the chart's cursor follows, the
    # readout names both times
    scrub(pg, t_s)
    assert pg.evaluate("() => window.tankside.replay.chart.cursorT") == pytest.approx(t_s, abs=1e-6)
    expect(pg.locator(".replay-readout")).to_contain_text(re.compile(r"s since the fish was placed · trial time \d+:\d\d"))


def test_play_pause_speed_and_jump_to_an_event(server, finished, pages):
    _exp, trials, _path, _paths = finished
    t = server.api("GET", f"/api/trials/{trials[0]['id']}")
    pg = pages.new()
    pg.goto(f"{server.url}/#/trials/{t['id']}")
    scrub(pg, 0)
    pg.get_by_label("Speed").select_option("30")
    pg.get_by_role("button", name="Play", exact=True).click()
    wait_for(lambda: pg.evaluate("() => window.tankside.replay.t") > 5, 10, "the replay to move")
    pg.get_by_role("button", name="Pause", exact=True).click()
    t1 = pg.evaluate("() => window.tankside.replay.t")
    pg.wait_for_timeout(300)
    assert pg.evaluate("() => window.tankside.replay.t") == t1, "the replay moved while paused"
    # jump to the stage event where the fish left the box
    ev = next(e for e in t["events"] if e["type"] == "stage" and e["text"].startswith("trial"))
    label = pg.get_by_label("Jump to an event")
    option = label.locator("option", has_text=f"stage: {ev['text']}"[:40]).first
    label.select_option(option.get_attribute("value"))
    # the first recorded sample at or after the event (samples every 0.2 s)
    t_jump = pg.evaluate("() => window.tankside.replay.t")
    assert ev["t_s"] - 1e-6 <= t_jump < ev["t_s"] + 0.2 + 1e-6
    expect(pg.locator(".replay-readout")).to_contain_text("trial time 0:00")
    # or from the events table
    scrub(pg, 0)
    pg.get_by_role("button", name=f"Replay from {ev['t_s']:.1f} s").first.click()
    assert pg.evaluate("() => window.tankside.replay.t") == pytest.approx(t_jump, abs=1e-9)


def test_finished_trials_show_key_figures_sortable(server, finished, pages):
    exp, trials, _path, _paths = finished
    pg = pages.new()
    pg.goto(f"{server.url}/#/queue")
    table = pg.get_by_role("region", name=f"Experiment {exp['name']}").get_by_role("table").filter(has_text="Finished (2)")
    expect(table).to_be_visible()
    header = table.get_by_role("columnheader", name=re.compile("Total following"))
    follow = {t["fish_tag"]: t["summary"]["follow_total_s"] for t in (server.api("GET", f"/api/trials/{x['id']}") for x in trials)}
    header.get_by_role("button").click()
    expect(header).to_have_attribute("aria-sort", "ascending")
    rows = lambda: [r.inner_text().split("\t")[1].strip() for r in table.get_by_role("row").all()[1:]]
    asc = sorted(follow, key=lambda k: follow[k])
    assert rows() == asc
    table.get_by_role("columnheader", name=re.compile("Total following")).get_by_role("button").click()
    expect(table.get_by_role("columnheader", name=re.compile("Total following"))).to_have_attribute("aria-sort", "descending")
    if follow[asc[0]] != follow[asc[1]]:
        assert rows() == asc[::-1]
    for tag, v in follow.items():
        expect(table.get_by_role("row").filter(has_text=tag)).to_contain_text(f"{v:.1f}")
    expect(pg.get_by_text(re.compile(r"competent: 1 analysed of 1"))).to_be_visible()


def test_a_foreign_robofish_file_replays_from_the_replays_folder(server, finished, pages):
    import shutil

    import h5py

    _exp, _trials, path, _paths = finished
    folder = server.data_dir / "replays"
    folder.mkdir(exist_ok=True)
    foreign = folder / "foreign.hdf5"
    shutil.copy(path, foreign)
    with h5py.File(foreign, "a") as f:  # a robofish file as another program writes it: no Tankside group
        del f["tankside"]
    track = read_track(foreign)
    assert track.tankside is None
    fish = np.asarray(track.fish[0].positions, dtype=float)
    frame = next(i for i in range(len(fish) // 10 * 5, len(fish), 5) if np.all(np.isfinite(fish[i])))  # a sample (every 5th frame)

    pg = pages.new()
    pg.goto(f"{server.url}/#/replays")
    pg.get_by_role("link", name="foreign.hdf5").click()
    expect(pg.get_by_role("heading", name="Replay of foreign.hdf5")).to_be_visible()
    expect(pg.get_by_label("Replay time (s since the fish was placed)")).to_be_visible()
    scrub(pg, frame / track.frequency_hz)
    drawn = pg.evaluate("() => window.tankside.replay.drawn")
    assert drawn["fish"] == pytest.approx(list(fish[frame]), abs=0.01)
    assert pg.evaluate("() => window.tankside.replay.tank.px(0)") > 0  # drawn on the page's tank
    # an unknown name is a 404 that says where the files go
    r = server.status("GET", "/api/replays/..%2Fdb.sqlite/trace")
    assert r[0] == 404
    assert "replays" in server.status("GET", "/api/replays/nothing.hdf5/trace")[1]["detail"]
