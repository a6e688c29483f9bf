"""No request reads a file the service was not given (issue 22, 1 and 4), through a real service with a
token set: a tank's ``background`` (and a camera video file) must name a file inside the data folder
(``backgrounds/``); an absolute path, ``..`` and a symbolic link out of the folder are a 422 with the
reason; the served background is a PNG the service decoded and encoded; tank names follow the name rule
of the published schema (no ``/``, ``..``, spaces, ``?`` or TABs)."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import httpx
import numpy as np
import pytest

from tests.support import http
from tests.support.server_process import TOKEN, ServerProcess, fast_config, unique

pytestmark = pytest.mark.integration  # starts real `tankside serve` processes (or PostgreSQL)


@pytest.fixture(scope="module")
def srv(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("paths")
    with ServerProcess(tmp / "data", config=fast_config(tmp), token=TOKEN) as s:
        yield s


def call(srv, method: str, path: str, body=None, token: str | None = TOKEN) -> httpx.Response:
    headers = {"Authorization": f"Bearer {token}"} if token else {}
    return http.request(method, srv.url + path, json=body, headers=headers, timeout=30)


SECRET = "not-for-requests 8c1f"


@pytest.fixture(scope="module")
def outside(srv, tmp_path_factory) -> Path:
    """A file outside the data folder (an image, so that only the path rule can keep it out)."""
    f = tmp_path_factory.mktemp("outside") / "secret.png"
    img = np.zeros((8, 8), np.uint8)
    cv2.putText(img, "x", (0, 7), cv2.FONT_HERSHEY_SIMPLEX, 0.2, 255)
    f.write_bytes(cv2.imencode(".png", img)[1].tobytes())
    return f


@pytest.mark.parametrize("background", [
    "/etc/hostname", "/etc/shadow", "../../../../etc/hostname", "backgrounds/../../etc/hostname",
    "../fast.toml", "pyproject.toml", "backgrounds/../server.log", "C:/Windows/win.ini",
])
def test_a_background_outside_the_backgrounds_folder_is_refused(srv, background):
    name = unique("bg")
    r = call(srv, "POST", "/api/tanks", {"name": name, "kind": "sim", "background": background})
    assert r.status_code == 422, r.text
    assert "background" in r.text and ("data folder" in r.text), r.text
    assert call(srv, "GET", f"/api/tanks/{name}").status_code == 404  # nothing stored
    # and not through an edit of an existing tank either
    ok = unique("bg")
    assert call(srv, "POST", "/api/tanks", {"name": ok, "kind": "sim"}).status_code == 201
    r = call(srv, "PATCH", f"/api/tanks/{ok}", {"background": background})
    assert r.status_code == 422, r.text
    assert call(srv, "GET", f"/api/tanks/{ok}").json()["background"] is None
    assert call(srv, "GET", f"/api/tanks/{ok}/background.png").status_code == 404


def test_an_absolute_path_to_an_image_is_refused_and_never_served(srv, outside):
    r = call(srv, "POST", "/api/tanks", {"name": unique("bg"), "kind": "sim", "background": str(outside)})
    assert r.status_code == 422 and "absolute" in r.text, r.text


def test_a_symbolic_link_out_of_the_folder_is_refused_at_the_request_and_at_reading(srv, outside):
    folder = srv.data_dir / "backgrounds"
    folder.mkdir(exist_ok=True)
    link = folder / f"{unique('link')}.png"
    link.symlink_to(outside)
    r = call(srv, "POST", "/api/tanks", {"name": unique("bg"), "kind": "sim", "background": f"backgrounds/{link.name}"})
    assert r.status_code == 422 and "symbolic link" in r.text, r.text
    # a good image first, replaced by a link out of the folder afterwards: not served
    good = folder / f"{unique('good')}.png"
    good.write_bytes(cv2.imencode(".png", np.full((6, 9), 77, np.uint8))[1].tobytes())
    name = unique("bg")
    r = call(srv, "POST", "/api/tanks", {"name": name, "kind": "sim", "background": good.name})
    assert r.status_code == 201, r.text
    assert r.json()["background"] == f"backgrounds/{good.name}"
    got = call(srv, "GET", f"/api/tanks/{name}/background.png")
    assert got.status_code == 200 and got.headers["content-type"] == "image/png"
    image = cv2.imdecode(np.frombuffer(got.content, np.uint8), cv2.IMREAD_UNCHANGED)
    assert image.shape == (6, 9) and int(image[0, 0]) == 77
    good.unlink()
    good.symlink_to(outside)
    assert call(srv, "GET", f"/api/tanks/{name}/background.png").status_code == 404
    # a file in the folder that is no image is not served either (only what the service decodes)
    good.unlink()
    good.write_text(SECRET)
    got = call(srv, "GET", f"/api/tanks/{name}/background.png")
    assert got.status_code == 404 and SECRET not in got.text


def test_a_camera_video_file_outside_the_data_folder_is_refused(srv):
    for camera in ("/etc/hostname", "../../../../etc/hostname", "../fast.toml"):
        r = call(srv, "POST", "/api/tanks", {"name": unique("cam"), "kind": "sim", "camera": camera})
        assert r.status_code == 422 and "camera" in r.text, (camera, r.text)


BAD_NAMES = ["room/b", "..", ".", "a b", "x?y", "a\tb", "-a", "a%2Fb", "é", "a" * 65]


def test_tank_names_follow_the_name_rule_of_the_published_schema(srv):
    doc = call(srv, "GET", "/openapi.json").json()
    pattern = doc["components"]["schemas"]["TankCreate"]["properties"]["name"]["pattern"]
    assert pattern == r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"
    for name in BAD_NAMES:
        assert not re.match(pattern, name)
        r = call(srv, "POST", "/api/tanks", {"name": name, "kind": "sim"})
        assert r.status_code == 422 and "name" in r.text, (name, r.status_code, r.text)
    names = [t["name"] for t in call(srv, "GET", "/api/tanks").json()]
    assert not [n for n in names if not re.match(pattern, n)], names
    ok = unique("room.b_1")
    assert call(srv, "POST", "/api/tanks", {"name": ok, "kind": "sim"}).status_code == 201
    assert call(srv, "POST", f"/api/tanks/{ok}/estop").json()["tank"] == ok  # every tank can be e-stopped
