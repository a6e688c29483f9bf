"""The 3-D viewer (server/viewer/scene.py): the scene follows the telemetry, trails span a fixed time, the
viewer's own web server answers; in Chromium the panel loads it through the service's /viewer/ and viser's
client connects back through it, on loopback and, with the saved token, beyond it."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from controller.config import TanksideConfig
from server.viewer.scene import CM, heading_wxyz, start_viewer, trail_segments
from tests.support import http


def test_heading_quaternion_turns_about_z():
    # heading pi/2: w = cos(pi/4) = 0.7071, z = sin(pi/4) = 0.7071; rotating +x by it gives +y
    w, x, y, z = heading_wxyz(math.pi / 2)
    assert (x, y) == (0.0, 0.0)
    assert w == pytest.approx(math.sqrt(0.5)) and z == pytest.approx(math.sqrt(0.5))
    # the rotated x axis: (1 - 2 z^2, 2 w z) = (0, 1)
    assert (1 - 2 * z * z, 2 * w * z) == pytest.approx((0.0, 1.0))


def test_trail_keeps_only_the_last_seconds_of_trial_time():
    # points at t = 0, 2, 4, 6 s; a 4 s window ending at t = 6 keeps t = 2, 4, 6 -> 2 segments
    pts = [(0.0, 0.0, 0.0), (10.0, 0.0, 2.0), (10.0, 10.0, 4.0), (0.0, 10.0, 6.0)]
    seg = trail_segments(pts, z_m=-0.02, window_s=4.0)
    assert seg.shape == (2, 2, 3)
    np.testing.assert_allclose(seg[0], [[0.10, 0.0, -0.02], [0.10, 0.10, -0.02]], atol=1e-6)
    np.testing.assert_allclose(seg[1], [[0.10, 0.10, -0.02], [0.0, 0.10, -0.02]], atol=1e-6)
    assert trail_segments(pts[:1], -0.02, 4.0).shape == (0, 2, 3)


def telemetry(i: int, trial_id: int = 1, robot=True) -> dict:
    a = 0.1 * i
    return {
        "type": "telemetry", "trial_id": trial_id, "step": i, "t_s": i * 0.04, "phase": "approach",
        "fish": [{"x_cm": 20 * math.cos(a), "y_cm": 20 * math.sin(a), "heading_rad": a + math.pi / 2}],
        "robot": {"x_cm": -10.0, "y_cm": 5.0 + i * 0.01, "heading_rad": 0.5} if robot else None,
        "target_cm": [3.0, 4.0],
    }


def wait_until(pred, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.02)
    return False


@pytest.fixture
def viewer():
    v = start_viewer("127.0.0.1", 0, TanksideConfig(), rate_hz=20)
    yield v
    v.close()


def test_the_scene_follows_the_telemetry(viewer):
    assert http.get(viewer.url, timeout=10).status_code == 200  # viser's page, from the viewer's port
    for i in range(200):
        viewer.update(telemetry(i))
    last = telemetry(199)
    assert wait_until(lambda: viewer._drawn_version == viewer._version)
    f = last["fish"][0]
    np.testing.assert_allclose(viewer._fish[0].position, (f["x_cm"] * CM, f["y_cm"] * CM, viewer._z), atol=1e-6)
    np.testing.assert_allclose(viewer._robot.position, (-0.10, (5.0 + 1.99) * CM, viewer._z), atol=1e-6)
    np.testing.assert_allclose(viewer._target.position, (0.03, 0.04, viewer._z), atol=1e-6)
    assert viewer._robot.visible and viewer._fish[0].visible
    # 200 messages but far fewer frames: drawing is throttled, never one frame per message
    assert viewer.updates == 200 and 1 <= viewer.frames_sent < 200
    # the trail spans 5 s of trial time: 125 steps of 0.04 s -> 125 segments at most
    assert 100 <= len(viewer._robot_trail_node.points) <= 125
    # each trail ends at its animal
    np.testing.assert_allclose(viewer._robot_trail_node.points[-1, 1], viewer._robot.position, atol=1e-6)
    np.testing.assert_allclose(viewer._fish_trail_nodes[0].points[-1, 1], viewer._fish[0].position, atol=1e-6)


def test_lost_robot_is_hidden_and_a_new_trial_clears_the_trails(viewer):
    for i in range(50):
        viewer.update(telemetry(i))
    viewer.update(telemetry(50, robot=False))
    assert wait_until(lambda: viewer._drawn_version == viewer._version)
    assert not viewer._robot.visible
    viewer.update(telemetry(0, trial_id=2))
    assert wait_until(lambda: viewer._drawn_version == viewer._version)
    assert len(viewer._fish_trail_nodes[0].points) == 0  # one point of the new trial: no segment yet


# ------------------------------------------------------------------- the panel's 3-D view, through the service
VIEWER_LABEL = "Tankside: the tank in 3-D"  # viser shows it once its WebSocket delivered the GUI


@pytest.fixture(scope="module")
def panel_service(tmp_path_factory):
    """The default set-up: on loopback, no token, the 3-D view on a free port."""
    from tests.support.panel_browser import PanelServer
    from tests.support.server_process import fast_config

    d = tmp_path_factory.mktemp("viewer-panel")
    with PanelServer(d / "data", config=fast_config(d), viewer=True) as srv:
        yield srv


def open_3d_view(pg, base_url: str):
    from tests.support.panel_browser import expect

    pg.goto(base_url + "/#/live")
    pg.get_by_text("3D view", exact=True).click()
    iframe = pg.get_by_title("3D view of the tank (viser)")
    expect(iframe).to_be_visible()
    return iframe


@pytest.mark.integration
@pytest.mark.browser
def test_the_panel_loads_the_3d_view_through_the_service(panel_service, pages):
    from tests.support.panel_browser import expect

    srv = panel_service
    pg = pages.new()
    iframe = open_3d_view(pg, srv.url)
    assert iframe.get_attribute("src") == srv.url + "/viewer/"  # the service's own host and port
    # viser's client connected back through /viewer: its GUI (sent over the WebSocket) is shown
    expect(pg.frame_locator(".viewer iframe").get_by_text(VIEWER_LABEL)).to_be_attached(timeout=30_000)
    # closing "3D view" unloads viser's client (its WebGL costs CPU while open). The iframe is same-origin, so
    # it shares the panel's renderer thread: with software WebGL on a loaded machine a click can wait over
    # 15 s for that thread (seen in CI), hence the longer wait for this one click.
    pg.get_by_text("3D view", exact=True).click(timeout=60_000)
    expect(iframe).to_have_count(0)


@pytest.mark.integration
@pytest.mark.browser
def test_beyond_loopback_the_panel_sends_the_saved_token_to_the_3d_view(tmp_path, pages):
    from tests.support.panel_browser import PanelServer, expect
    from tests.support.server_process import TOKEN, fast_config

    with PanelServer(tmp_path / "data", config=fast_config(tmp_path), host="127.0.0.2", token=TOKEN,
                     viewer=True) as srv:
        assert http.get(srv.url + "/viewer/").status_code == 401  # beyond loopback: reads need the token
        pg = pages.new()
        pg.add_init_script(f"localStorage.setItem('tankside.token', {TOKEN!r})")  # saved under "Access token"
        open_3d_view(pg, srv.url)
        frame = pg.frame_locator(".viewer iframe")
        expect(frame.get_by_text(VIEWER_LABEL)).to_be_attached(timeout=30_000)
        # the token went as the cookie, for the 3-D view's path only
        cookies = pg.context.cookies(srv.url + "/viewer/")
        assert [(c["name"], c["path"], c["sameSite"]) for c in cookies] == [("tankside_token", "/viewer", "Strict")]
        assert pg.context.cookies(srv.url + "/api/live") == []
