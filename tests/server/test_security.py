"""The request gate (server/access/gate.py) through a real service: no other web page can drive the tank
(Origin, JSON-only bodies), no rebound DNS name is served (Host), bodies are bounded and the token is
checked before the body is read; beyond loopback reads and the live stream need the token too, and the
token can come from the environment or a file."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time

import httpx
import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from tests.support import http
from tests.support.server_process import TOKEN, ServerProcess, fast_config, unique

pytestmark = pytest.mark.integration  # starts a real `tankside serve` process

EVIL = "http://evil.example"


@pytest.fixture(scope="module")
def open_server(tmp_path_factory):
    folder = tmp_path_factory.mktemp("gate")
    with ServerProcess(folder / "data", config=fast_config(folder, trial_duration_s=600.0), speed=1.0) as srv:
        yield srv


def _queued_trial(srv) -> dict:
    with srv.client() as c:
        f = c.register_fish(unique("gate"))
        e = c.create_experiment(unique("gate-exp"), "fixed")
        return c.queue_trial(e["id"], fish_id=f["id"])


def test_another_web_page_cannot_start_abort_or_queue(open_server):
    srv = open_server
    t = _queued_trial(srv)
    # the requests a page on another site can make without a preflight: form and text/plain posts
    r = http.post(f"{srv.url}/api/trials/{t['id']}/start",
                   headers={"Origin": EVIL, "Content-Type": "application/x-www-form-urlencoded"})
    assert r.status_code == 403 and "evil.example" in r.json()["detail"]
    r = http.post(f"{srv.url}/api/trials/{t['id']}/abort", content=b"x",
                   headers={"Origin": EVIL, "Content-Type": "text/plain"})
    assert r.status_code == 403
    r = http.post(f"{srv.url}/api/experiments/{t['experiment_id']}/trials", json={}, headers={"Origin": EVIL})
    assert r.status_code == 403
    assert http.get(f"{srv.url}/api/trials/{t['id']}").json()["status"] == "queued"  # nothing happened
    # without an Origin (not a browser) a form body is refused too: JSON only
    r = http.post(f"{srv.url}/api/trials/{t['id']}/abort", content=b"a=1",
                   headers={"Content-Type": "application/x-www-form-urlencoded"})
    assert r.status_code == 415 and "application/json" in r.json()["detail"]
    r = http.post(f"{srv.url}/api/fish", content=json.dumps({"tag": "plain"}), headers={"Content-Type": "text/plain"})
    assert r.status_code == 415
    # the panel's own origin works
    r = http.post(f"{srv.url}/api/trials/{t['id']}/abort", headers={"Origin": srv.url})
    assert r.status_code == 200 and r.json()["status"] == "aborted"


def test_a_rebound_host_name_is_not_served(open_server):
    srv = open_server
    r = http.get(f"{srv.url}/api/fish", headers={"Host": "attacker.example"})
    assert r.status_code == 421 and "attacker.example" in r.json()["detail"]
    r = http.post(f"{srv.url}/api/fish", json={"tag": unique("rebind")}, headers={"Host": f"attacker.example:{srv.port}"})
    assert r.status_code == 421
    for host in (f"localhost:{srv.port}", f"127.0.0.1:{srv.port}", "127.0.0.1"):
        assert http.get(f"{srv.url}/api/health", headers={"Host": host}).status_code == 200


def test_the_live_stream_refuses_another_origin(open_server):
    srv = open_server
    with pytest.raises(InvalidStatus):
        with connect(srv.ws_url, origin=EVIL, open_timeout=5):
            pass
    with connect(srv.ws_url, origin=srv.url, open_timeout=5) as ws:
        assert json.loads(ws.recv(timeout=5))["type"] == "hello"


def _raw(srv, head: bytes, body: bytes = b"", timeout_s: float = 5.0) -> tuple[int, bytes]:
    with socket.create_connection(("127.0.0.1", srv.port), timeout=timeout_s) as s:
        s.sendall(head + body)
        data = b""
        while b"\r\n\r\n" not in data:
            chunk = s.recv(65536)
            if not chunk:
                break
            data += chunk
    status = int(data.split(b" ", 2)[1]) if data else 0
    return status, data


def test_another_method_on_an_api_path_is_405_with_the_methods_it_has(open_server):
    srv = open_server
    t = _queued_trial(srv)
    r = http.put(f"{srv.url}/api/fish", json={})
    assert r.status_code == 405
    assert {"GET", "POST"} <= set(r.headers["allow"].split(", ")) <= {"GET", "HEAD", "POST"}
    assert "PUT is not a method of /api/fish" in r.json()["detail"]
    # a path with a parameter: the trial's own path takes GET and PATCH, its start only POST
    r = http.delete(f"{srv.url}/api/trials/{t['id']}/start")
    assert r.status_code == 405 and r.headers["allow"] == "POST"
    r = http.post(f"{srv.url}/api/trials/{t['id']}")
    assert r.status_code == 405 and {"GET", "PATCH"} <= set(r.headers["allow"].split(", "))


def test_bodies_are_bounded(open_server):
    srv = open_server
    big = json.dumps({"tag": "x", "notes": "n" * 200_000}).encode()
    r = http.post(f"{srv.url}/api/fish", content=big, headers={"Content-Type": "application/json"})
    assert r.status_code == 413 and "at most" in r.json()["detail"]

    def chunks():
        for _ in range(50):
            yield b" " * 10_000

    r = http.post(f"{srv.url}/api/fish", content=chunks(), headers={"Content-Type": "application/json"})
    assert r.status_code == 413
    # a body announced as 200 MB is refused at once, from its Content-Length, without reading it
    status, _ = _raw(srv, b"POST /api/fish HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                          b"Content-Length: 200000000\r\n\r\n")
    assert status == 413


def test_the_token_is_checked_before_the_body_is_read(tmp_path):
    with ServerProcess(tmp_path / "data", config=fast_config(tmp_path), token=TOKEN) as srv:
        t0 = time.monotonic()
        # headers only: the 200 MB never come; the answer must not wait for them
        status, data = _raw(srv, b"POST /api/fish HTTP/1.1\r\nHost: 127.0.0.1\r\nContent-Type: application/json\r\n"
                                 b"Content-Length: 200000000\r\n\r\n")
        assert status == 401 and b"www-authenticate: bearer" in data.lower()
        assert time.monotonic() - t0 < 4.0
        # a small body without the token: 401 as well, and with it the request works
        assert http.post(srv.url + "/api/fish", json={"tag": "a"}).status_code == 401
        ok = http.post(srv.url + "/api/fish", json={"tag": "a"}, headers={"Authorization": f"Bearer {TOKEN}"})
        assert ok.status_code == 201
        # on loopback reads stay open
        assert http.get(srv.url + "/api/fish").status_code == 200


def _serve(tmp_path, env: dict, host: str, *args: str) -> ServerProcess:
    return ServerProcess(tmp_path / "data", config=fast_config(tmp_path), host=host, extra_args=args, env=env)


def test_beyond_loopback_reads_and_the_live_stream_need_the_token_from_the_environment(tmp_path):
    # TANKSIDE_TOKEN in the environment is used (not overwritten by an absent --token)
    with _serve(tmp_path, {"TANKSIDE_TOKEN": TOKEN}, "0.0.0.0") as srv:
        for path in ("/api/fish", "/api/trials", "/api/live", "/api/trials/1/track", "/api/audit"):
            r = http.get(srv.url + path)
            assert r.status_code == 401, path
        assert http.get(srv.url + "/api/health").json()["auth"] is True  # monitors need no token
        assert http.get(srv.url + "/").status_code == 200  # the panel loads and asks for the token
        auth = {"Authorization": f"Bearer {TOKEN}"}
        assert http.get(srv.url + "/api/fish", headers=auth).status_code == 200
        with pytest.raises(InvalidStatus):
            with connect(srv.ws_url, open_timeout=5):
                pass
        with connect(srv.ws_url, additional_headers=auth, open_timeout=5) as ws:
            assert json.loads(ws.recv(timeout=5))["type"] == "hello"
        with srv.client(token=TOKEN) as c:  # the Python client sends it on the stream too
            assert next(c.stream(max_messages=1, timeout_s=10))["type"] == "hello"
        # a browser cannot set headers on a WebSocket: the token as a sub-protocol
        with connect(srv.ws_url, subprotocols=["tankside", f"bearer.{TOKEN}"], open_timeout=5) as ws:
            assert ws.subprotocol == "tankside"
            assert json.loads(ws.recv(timeout=5))["type"] == "hello"


def test_the_token_from_a_file(tmp_path):
    token_file = tmp_path / "token.txt"
    token_file.write_text(TOKEN + "\n")
    with _serve(tmp_path, {}, "127.0.0.2", "--token-file", str(token_file)) as srv:
        url = srv.url
        assert http.get(url + "/api/fish").status_code == 401
        assert http.get(url + "/api/fish", headers={"Authorization": f"Bearer {TOKEN}"}).status_code == 200
    # a token file that is missing is one line, exit 2
    r = subprocess.run([sys.executable, "-m", "server.cli", "serve", "--host", "127.0.0.2", "--port", "0",
                        "--data", str(tmp_path / "d2"), "--token-file", str(tmp_path / "nope")],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "nope" in r.stderr and "Traceback" not in r.stderr


def test_an_unhandled_error_is_a_json_500_and_the_connection_stays_usable():
    """The gate around a real uvicorn server: an exception no handler answered becomes a JSON 500, and
    the next request on the same keep-alive connection is served (Starlette's own handler closed it)."""
    import threading

    import uvicorn
    from starlette.applications import Starlette
    from starlette.responses import JSONResponse
    from starlette.routing import Route

    from server.access.tokens import TokenCheck
    from server.access.gate import RequestGuard
    from tests.support.server_process import free_port

    def boom(_request):
        raise RuntimeError("a bug")

    def fine(_request):
        return JSONResponse({"ok": True})

    app = Starlette(routes=[Route("/boom", boom), Route("/fine", fine)])
    app.add_middleware(RequestGuard, tokens=TokenCheck(None))
    port = free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="critical"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        wait = time.monotonic() + 10
        while not server.started and time.monotonic() < wait:
            time.sleep(0.05)
        with httpx.Client(base_url=f"http://127.0.0.1:{port}") as http:
            r = http.get("/boom")
            assert r.status_code == 500 and "RuntimeError" in r.json()["detail"]
            assert http.get("/fine").json() == {"ok": True}
            assert http.get("/boom").status_code == 500 and http.get("/fine").status_code == 200
    finally:
        server.should_exit = True
        thread.join(10)
