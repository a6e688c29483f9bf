"""The trial page's video (web/video.js): a finished camera trial's <video> plays beside the tank drawing
and follows the replay: scrubbing the slider, playing and jumping to an event leave the video's
currentTime on the frame taken at or before the slider's time (within one frame), and the overlay of
the corners and tracked poses can be switched on. A real service with a simulated tank tracked from its
rendered camera, headless Chromium."""

from __future__ import annotations

import pytest

pytest.importorskip("av", reason="PyAV is not installed (pip install -e .)")

from tests.support.panel_browser import PanelServer, expect, wait_for  # noqa: E402
from tests.support.server_process import fast_config  # noqa: E402

pytestmark = [pytest.mark.integration, pytest.mark.browser]
SLIDER = "Replay time (s since the fish was placed)"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    d = tmp_path_factory.mktemp("web-video")
    # the lid and the box go early: a fish that stays in the box (the seed is drawn afresh) would stretch the
    # trial at speed 2 by minutes (the default 180 s + 180 s)
    cfg = fast_config(d, acclimatisation_s=1.0, trial_duration_s=6.0, lid_prompt_after_s=3.0, box_prompt_after_s=3.0)
    with PanelServer(d / "data", config=cfg, speed=2.0, tank="sim") as srv:
        yield srv


@pytest.fixture(scope="module")
def trial(server):
    server.api("POST", "/api/tanks", {"name": "cam", "kind": "sim", "tracking": "camera",
                                      "config": {"camera": {"resolution_px": 384}}})
    exp = server.api("POST", "/api/experiments", {"name": "video", "control_mode": "fixed", "trial_duration_s": 6})
    f = server.api("POST", "/api/fish", {"tag": "V-1"})
    t = server.api("POST", f"/api/experiments/{exp['id']}/trials", {"fish_id": f["id"]})
    server.api("POST", f"/api/trials/{t['id']}/start", {"tank": "cam"})
    done = wait_for(lambda: (x := server.api("GET", f"/api/trials/{t['id']}"))["status"] == "completed" and x,
                    120, "the camera trial to complete")
    assert done["video_available"]
    return done, server.api("GET", f"/api/trials/{t['id']}/video/index")


def frame_time(index: dict, t: float) -> float:
    """The time of the frame taken at or before t (the index's own times)."""
    ts = [x for x in index["t_s"] if x <= t + 1e-9]
    return ts[-1] if ts else index["t_s"][0]


def shows_the_frame_of(index: dict, t: float, got: float) -> bool:
    """The video stands at the frame taken at or before the replay's time ``t``: within one frame of ``t``,
    unless the frames after it were dropped (the encoder drops what it cannot take in time; under load many)."""
    fps = index["fps"]
    if abs(got - frame_time(index, t)) > 0.5 / fps:
        return False
    return abs(got - t) <= 1.0 / fps + 1e-3 or index["dropped"] > 0


def settled(pg, index: dict, expected: float) -> float:
    """The time on the track's clock (s) of the video's position once it has seeked near the frame taken at
    ``expected`` (fails after a timeout). The video's own clock starts at its first frame, taken at
    ``index["t_s"][0]`` (later than 0 when the encoder dropped the first frames, as under load)."""
    first, fps = index["t_s"][0], index["fps"]
    v = wait_for(lambda: (v := pg.evaluate("() => { const v = document.getElementById('trial-video'); "
                                           "return v && !v.seeking && v.readyState >= 2 ? v.currentTime : null }")) is not None
                 and abs(v + first - expected) <= 1.0 / fps and v, 20, f"the video at {expected:.3f} s of the track")
    return v + first


def test_the_video_follows_the_slider_play_and_event_jumps_within_one_frame(server, trial, pages):
    done, index = trial
    pg = pages.new()
    pg.goto(f"{server.url}/#/trials/{done['id']}")
    expect(pg.locator("#trial-video")).to_be_visible(timeout=20000)
    wait_for(lambda: pg.evaluate("() => document.getElementById('trial-video').readyState >= 1"), 20, "the video's metadata")
    slider = pg.get_by_label(SLIDER)
    for t in (1.0, 2.37, 4.51, 0.13):  # also times between the trace's samples and between frames
        slider.evaluate("(e, t) => { e.value = String(t); e.dispatchEvent(new Event('input', {bubbles: true})); }", t)
        got = settled(pg, index, frame_time(index, t))
        assert shows_the_frame_of(index, t, got), (t, got, index["dropped"])
    # play, then pause: the video stands at the replay's time
    pg.get_by_role("button", name="Play", exact=True).click()
    pg.wait_for_timeout(700)
    pg.get_by_role("button", name="Pause", exact=True).click()
    t = pg.evaluate("() => window.tankside.replay.t")
    got = settled(pg, index, frame_time(index, t))
    assert shows_the_frame_of(index, t, got), (t, got, index["dropped"])
    # jump to an event: the slider's time and the video's agree
    jump = pg.get_by_label("Jump to an event")
    values = jump.locator("option").evaluate_all("os => os.map(o => o.value).filter(v => v !== '')")
    assert values, "the trial has events to jump to"
    jump.select_option(values[-1])
    t = pg.evaluate("() => window.tankside.replay.t")
    got = settled(pg, index, frame_time(index, t))
    assert shows_the_frame_of(index, t, got), (t, got, index["dropped"])
    # the overlay of the corners and the tracked poses
    pg.get_by_label("Overlay the tank's corners and the tracked poses").check()
    drawn = pg.evaluate("""() => { const c = document.querySelector('.video-overlay');
        const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
        for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n; }""")
    assert drawn > 100, drawn


def test_a_retrack_started_from_the_trial_page_is_drawn_beside_the_live_track(server, trial, pages):
    """"Re-track the video" starts a re-track in the service; its progress shows, then the choice of the
    track to draw and the median distance; "both" draws the re-tracked animals as outlines over the live
    ones (other pixels than the live track alone), "re-track" draws the re-tracked poses."""
    done, _ = trial
    pg = pages.new()
    pg.goto(f"{server.url}/#/trials/{done['id']}")
    button = pg.get_by_role("button", name="Re-track the video")
    expect(button).to_be_visible(timeout=20000)
    button.click()
    card = pg.get_by_role("region", name="Re-track")
    expect(card).to_contain_text("Re-tracking (job", timeout=20000)  # the progress, while it runs
    expect(button).to_be_disabled()
    expect(card).to_contain_text("median distance of the fish to the live track", timeout=300000)
    expect(button).to_be_enabled()
    jobs = server.api("GET", f"/api/trials/{done['id']}/retracks")["retracks"]
    d = jobs[-1]["result"]["fish_distance_median_cm"]
    expect(card).to_contain_text(f"{d:.2f} cm")
    choice = pg.get_by_label("Track in the replay")
    # a moment from 3 s on whose frame is in the video (the encoder drops frames on a loaded machine, never
    # waiting for them: a dropped frame has no re-tracked pose), and where the live track has the fish too
    retrace = server.api("GET", f"/api/trials/{done['id']}/retracks/{jobs[-1]['job_id']}/trace")
    live = server.api("GET", f"/api/trials/{done['id']}/trace")
    t_at = next(t for t, re_xy, live_xy in zip(retrace["t_s"], retrace["fish_xy"], live["fish_xy"])
                if t >= 3.0 and re_xy is not None and live_xy is not None)
    pg.get_by_label(SLIDER).evaluate(f"(e) => {{ e.value = '{t_at}'; e.dispatchEvent(new Event('input', {{bubbles: true}})); }}")
    live_pixels = pg.evaluate("() => document.querySelector('canvas.tank.paths').toDataURL()")
    assert pg.evaluate("() => window.tankside.replay.drawn.track") == "live"
    choice.select_option(f"both:{jobs[-1]['job_id']}")
    wait_for(lambda: pg.evaluate("() => window.tankside.replay.drawn.track") == "both", 10, "both tracks drawn")
    drawn = pg.evaluate("() => window.tankside.replay.drawn")
    assert drawn["outlines"][0] is not None, drawn  # the re-tracked fish at this moment
    # the outline is the re-track's pose of this very sample, the fish the live track's (the same clock). The
    # panel's drawing is checked here against the samples it draws; how close the re-track comes to the live
    # track is tests/server/test_video.py's (a median under 0.5 cm there). Not each frame agrees (a CI run drew
    # one 2.75 cm apart, the fish darting), and under a fully loaded machine this 6-s trial's re-track once
    # lost the fish in 126 of 391 frames (a median of 20 cm; docs/video.md "Re-tracking")
    i = drawn["i"]
    assert retrace["t_s"][i] == pytest.approx(live["t_s"][i]) == pytest.approx(drawn["t_s"])
    assert drawn["outlines"][0] == pytest.approx(retrace["fish_xy"][i], abs=1e-6)
    assert drawn["fish"] == pytest.approx(live["fish_xy"][i], abs=1e-6)
    assert pg.evaluate("() => document.querySelector('canvas.tank.paths').toDataURL()") != live_pixels
    choice.select_option(f"second:{jobs[-1]['job_id']}")
    wait_for(lambda: pg.evaluate("() => window.tankside.replay.drawn.track") == "second", 10, "the re-track drawn")
    drawn = pg.evaluate("() => window.tankside.replay.drawn")
    assert drawn["fish"] == retrace["fish_xy"][drawn["i"]] and drawn["outlines"] == []
    choice.select_option("live")
    wait_for(lambda: pg.evaluate("() => window.tankside.replay.drawn.track") == "live", 10, "the live track again")
