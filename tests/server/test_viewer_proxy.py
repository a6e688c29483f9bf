"""The 3-D view through the service (server/viewer/proxy.py) with a real service and viser: beyond
loopback its page and its WebSocket need the token like every other read (header, the panel's cookie,
or the WebSocket sub-protocol); viser's own messages arrive through the relay; viser itself listens on
127.0.0.1 only."""

from __future__ import annotations

import socket
import struct

import httpx
import msgspec
import pytest
import viser
import zstandard
from websockets.exceptions import ConnectionClosed, InvalidStatus
from websockets.sync.client import connect

from tests.support import http
from tests.support.server_process import TOKEN, ServerProcess, fast_config, free_port

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

VISER_PROTOCOL = f"viser-v{viser.__version__}"
EVIL = "http://evil.example"


class ViewerServer(ServerProcess):
    """The test service with the 3-D viewer on a chosen free port."""

    def __init__(self, *args, viewer_port: int, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.viewer_port = viewer_port

    def command(self) -> list[str]:
        return [c for c in super().command() if c != "--no-viewer"] + ["--viewer-port", str(self.viewer_port)]

    @property
    def viewer_ws(self) -> str:
        return f"ws://{self.address}:{self.port}/viewer"


def viser_messages(frame: bytes) -> list[dict]:
    """viser's wire format: sizes of the msgpack before and after zstd, the compressed msgpack, binary data."""
    raw, packed = struct.unpack_from("<QQ", frame)
    inner = zstandard.ZstdDecompressor().decompress(frame[16:16 + packed], max_output_size=raw)
    return msgspec.msgpack.decode(inner)["messages"]


def scene_names(ws, timeout_s: float = 10.0) -> set[str]:
    """The scene node names of the messages viser sends on connect (until the tank's floor arrived)."""
    names: set[str] = set()
    while "/tank/floor" not in names:
        frame = ws.recv(timeout=timeout_s)
        assert isinstance(frame, bytes), "viser sends binary frames"
        names |= {m.get("name") for m in viser_messages(frame) if isinstance(m.get("name"), str)}
    return names


def reachable(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=2):
            return True
    except OSError:
        return False


@pytest.fixture(scope="module")
def guarded(tmp_path_factory):
    """Listening on every address with a token: reads need it (the default beyond loopback)."""
    folder = tmp_path_factory.mktemp("viewer-gate")
    with ViewerServer(folder / "data", config=fast_config(folder), host="0.0.0.0", token=TOKEN,
                      viewer_port=free_port()) as srv:
        yield srv


def test_without_the_token_the_3d_view_answers_401_and_refuses_its_websocket(guarded):
    srv = guarded
    for path in ("/viewer/", "/viewer/index.html", "/viewer"):
        r = http.get(srv.url + path)
        assert r.status_code == 401, path
        assert r.headers["www-authenticate"] == "Bearer" and "Access token" in r.json()["detail"]
    assert httpx.head(srv.url + "/viewer/").status_code == 401
    r = http.get(srv.url + "/viewer/", headers={"Host": "attacker.example", "Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 421  # a rebound DNS name is not served, as everywhere
    assert http.get(srv.url + "/viewer/", headers={"Cookie": "tankside_token=wrong-token-1"}).status_code == 401
    assert http.get(srv.url + "/viewer/", headers={"Authorization": "Bearer wrong-token-1"}).status_code == 401
    with pytest.raises(InvalidStatus) as refused:
        with connect(srv.viewer_ws, subprotocols=[VISER_PROTOCOL], open_timeout=5):
            pass
    assert refused.value.response.status_code == 403
    # the token in the cookie, but from another site's page: refused by its Origin
    with pytest.raises(InvalidStatus):
        with connect(srv.viewer_ws, subprotocols=[VISER_PROTOCOL], origin=EVIL, open_timeout=5,
                     additional_headers={"Cookie": f"tankside_token={TOKEN}"}):
            pass
    # the cookie counts for the 3-D view only: not for the API, and never for a change
    cookie = {"Cookie": f"tankside_token={TOKEN}"}
    assert http.get(srv.url + "/api/fish", headers=cookie).status_code == 401
    assert http.post(srv.url + "/api/fish", json={"tag": "by-cookie"}, headers=cookie).status_code == 401
    with pytest.raises(InvalidStatus):
        with connect(srv.ws_url, open_timeout=5, additional_headers=cookie):
            pass


def test_with_the_token_the_page_and_viser_messages_come_through(guarded):
    srv = guarded
    live = http.get(srv.url + "/api/live", headers={"Authorization": f"Bearer {TOKEN}"}).json()
    assert live["viewer_url"] == "/viewer/"  # a path of the service, valid on any host
    r = http.get(srv.url + "/viewer/", headers={"Authorization": f"Bearer {TOKEN}"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert "<title>Viser</title>" in r.text and len(r.content) > 100_000  # viser's client, one file
    assert r.headers["content-encoding"] == "gzip"  # passed on as viser sent it
    assert "frame-ancestors 'self'" in r.headers["content-security-policy"]
    # the panel's way: the cookie on the page and on viser's WebSocket, from the panel's own origin
    r = http.get(srv.url + "/viewer/", headers={"Cookie": f"tankside_token={TOKEN}"})
    assert r.status_code == 200 and "<title>Viser</title>" in r.text
    # next to another application's cookies on the same host, one of them malformed
    r = http.get(srv.url + "/viewer/", headers={"Cookie": f'other="a b"; bad{{=1; tankside_token={TOKEN}; x=2'})
    assert r.status_code == 200
    with connect(srv.viewer_ws, subprotocols=[VISER_PROTOCOL], origin=srv.url, open_timeout=5, max_size=None,
                 additional_headers={"Cookie": f"tankside_token={TOKEN}"}) as ws:
        assert ws.subprotocol == VISER_PROTOCOL  # viser's choice, passed back
        names = scene_names(ws)
        assert {"/tank/floor", "/tank/wall_east", "/tank/start_box", "/robot/replica"} <= names
    # a script's way: the header, or the sub-protocol "bearer.<token>" as on /ws/live
    with connect(srv.viewer_ws, subprotocols=[VISER_PROTOCOL], open_timeout=5, max_size=None,
                 additional_headers={"Authorization": f"Bearer {TOKEN}"}) as ws:
        assert "/tank/floor" in scene_names(ws)
    with connect(srv.viewer_ws + "/", subprotocols=[VISER_PROTOCOL, f"bearer.{TOKEN}"], open_timeout=5,
                 max_size=None) as ws:
        assert ws.subprotocol == VISER_PROTOCOL
        assert "/tank/floor" in scene_names(ws)


def test_viser_listens_on_loopback_only_and_the_relay_passes_closes_and_bounds_messages(guarded):
    srv = guarded
    # the service answers on every address (127.0.0.2 too); viser on 127.0.0.1 only
    assert reachable("127.0.0.2", srv.port)
    assert reachable("127.0.0.1", srv.viewer_port) and not reachable("127.0.0.2", srv.viewer_port)
    auth = {"Authorization": f"Bearer {TOKEN}"}
    # viser's own close (a client of another version: 1002 and its reason) reaches the browser
    with connect(srv.viewer_ws, subprotocols=["viser-v0.0.0"], additional_headers=auth, open_timeout=5) as ws:
        with pytest.raises(ConnectionClosed):
            ws.recv(timeout=10)
        assert ws.close_code == 1002 and "Version mismatch" in ws.close_reason
    # a message from the browser over 1 MiB closes the connection with 1009 (message too big)
    with connect(srv.viewer_ws, subprotocols=[VISER_PROTOCOL], additional_headers=auth, open_timeout=5,
                 max_size=None) as ws:
        scene_names(ws)
        ws.send(b"\0" * (1024 * 1024 + 1))
        with pytest.raises(ConnectionClosed):
            while True:
                ws.recv(timeout=10)
        assert ws.close_code == 1009 and "larger than" in ws.close_reason
    # and the view still serves the next client
    with connect(srv.viewer_ws, subprotocols=[VISER_PROTOCOL], additional_headers=auth, open_timeout=5,
                 max_size=None) as ws:
        assert "/tank/floor" in scene_names(ws)


def test_with_reads_open_viser_still_listens_on_loopback_only(tmp_path):
    # every address, a token for changes only: the view is open to read, but only through the service
    srv = ViewerServer(tmp_path / "data", config=fast_config(tmp_path), host="0.0.0.0", token=TOKEN,
                       viewer_port=free_port(), extra_args=("--no-reads-need-token",))
    with srv:
        assert http.get(srv.url + "/api/live").json()["viewer_url"] == "/viewer/"
        assert http.get(f"http://127.0.0.2:{srv.port}/viewer/").status_code == 200
        assert reachable("127.0.0.1", srv.viewer_port) and not reachable("127.0.0.2", srv.viewer_port)
        with connect(f"ws://127.0.0.2:{srv.port}/viewer", subprotocols=[VISER_PROTOCOL], open_timeout=5,
                     max_size=None) as ws:
            assert "/tank/floor" in scene_names(ws)


def test_without_the_view_its_path_says_so(server):
    # the shared test service runs with --no-viewer (on loopback, no token)
    r = http.get(server.url + "/viewer/")
    assert r.status_code == 404 and "--no-viewer" in r.json()["detail"]
    assert http.get(server.url + "/api/live").json()["viewer_url"] is None
    with pytest.raises(InvalidStatus):
        with connect(f"ws://{server.address}:{server.port}/viewer", subprotocols=[VISER_PROTOCOL], open_timeout=5):
            pass
