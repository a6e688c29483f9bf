"""A foreign file with two fish and no robot (a live pair) replays with both fish in headless Chromium: two
fish drawn on the canvas in two colours, a legend naming both and no robot, no start box, the slider at the
start; a robot file whose orientations are flipped in y against its motion is drawn as the motion shows,
and the page says so (server/tank/track_reading.py, controller/tracks/orientation.py)."""

from __future__ import annotations

import subprocess
import sys

import h5py
import numpy as np
import pytest

from controller.tracks.orientation import orientation_verdict
from tests.support.panel_browser import PanelServer, expect
from tests.support.server_process import fast_config

pytestmark = [pytest.mark.integration, pytest.mark.browser]


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pairs")
    with PanelServer(folder / "data", config=fast_config(folder)) as srv:
        yield srv


def simulate(out, *args):
    subprocess.run([sys.executable, "-m", "server.cli", "simulate", *args, "--seed", "3", "--out", str(out)],
                   check=True, capture_output=True, timeout=300)


def as_foreign(path):
    with h5py.File(path, "a") as f:  # as another program writes it: no Tankside group
        del f["tankside"]


def colour_pixels(pg, rgb) -> int:
    return pg.evaluate("""(rgb) => {
        const c = document.querySelector('canvas.tank'); const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
        let n = 0;
        for (let i = 0; i < d.length; i += 4) if (Math.abs(d[i] - rgb[0]) < 6 && Math.abs(d[i + 1] - rgb[1]) < 6 && Math.abs(d[i + 2] - rgb[2]) < 6 && d[i + 3] > 200) n++;
        return n;
    }""", rgb)


def test_a_live_pair_replays_both_fish_and_no_robot(server, pages):
    folder = server.data_dir / "replays"
    folder.mkdir(exist_ok=True)
    pair = folder / "pair.hdf5"
    simulate(pair, "--fish", "2", "--robot", "none", "--duration", "60")
    as_foreign(pair)
    tr = server.api("GET", "/api/replays/pair.hdf5/trace")
    assert len(tr["fish"]) == 2 and tr["robot"] is None and tr["start_box"] is False
    assert all(any(p is not None for p in f["xy"]) for f in tr["fish"])

    pg = pages.new()
    pg.goto(f"{server.url}/#/replays/pair.hdf5")
    expect(pg.get_by_role("heading", name="Replay of pair.hdf5")).to_be_visible()
    expect(pg.get_by_label("Replay time (s since the fish was placed)")).to_be_visible()
    slider = pg.get_by_label("Replay time (s since the fish was placed)")
    assert float(slider.input_value()) == pytest.approx(tr["t_s"][0])  # the slider starts at the start
    legend = pg.locator(".tank-col .legend")
    for f in tr["fish"]:
        expect(legend).to_contain_text(f"fish {f['name']}")
    expect(legend).not_to_contain_text("robot")
    expect(legend).not_to_contain_text("start box")
    expect(pg.get_by_role("list", name="What the file holds")).to_contain_text("2 fish in the file, no robot")
    drawn = pg.evaluate("() => window.tankside.replay.drawn")
    assert len(drawn["fishes"]) == 2 and all(f["xy"] for f in drawn["fishes"])
    # both fish on the canvas, each in its colour; no box drawn
    assert colour_pixels(pg, [0xe6, 0x7e, 0x22]) > 10, "the first fish is not drawn"
    assert colour_pixels(pg, [0xc2, 0x18, 0x5b]) > 10, "the second fish is not drawn"
    assert colour_pixels(pg, [0x8a, 0x6a, 0x33]) == 0, "a start box is drawn for a file without one"


def test_orientations_flipped_in_y_are_drawn_as_the_motion_shows(server, pages, tmp_path):
    folder = server.data_dir / "replays"
    folder.mkdir(exist_ok=True)
    robot = folder / "flipped.hdf5"
    simulate(robot, "--mode", "fixed", "--duration", "120")
    as_foreign(robot)
    with h5py.File(robot, "a") as f:
        name = next(n for n in f["entities"] if "robot" in n.lower() or f["entities"][n].attrs.get("category") in ("robot", b"robot"))
        o = f["entities"][name]["orientations"]
        fixed = np.array(o[()], dtype=np.float64)
        before = orientation_verdict(np.array(f["entities"][name]["positions"][()]), fixed)
        fixed[:, 1] *= -1  # sin negated: flipped in y
        o[...] = fixed.astype(o.dtype)
    assert before == "agrees"
    tr = server.api("GET", "/api/replays/flipped.hdf5/trace")
    assert any("flipped in y" in n for n in tr["notes"]), tr["notes"]
    # the heading drawn agrees with the motion: compare with the direction to the next moving sample
    xy, heads = tr["robot"]["xy"], tr["robot"]["heading_rad"]
    agree = []
    for i in range(len(xy) - 1):
        if xy[i] and xy[i + 1] and heads[i] is not None:
            d = np.subtract(xy[i + 1], xy[i])
            if np.hypot(*d) > 1.0:
                agree.append(np.cos(np.arctan2(d[1], d[0]) - heads[i]))
    assert len(agree) > 20 and np.mean(agree) > 0.5, np.mean(agree)
    pg = pages.new()
    pg.goto(f"{server.url}/#/replays/flipped.hdf5")
    expect(pg.get_by_role("list", name="What the file holds")).to_contain_text("flipped in y against its motion")
