"""The 3-D view through the service: ``/viewer/`` serves viser's page, ``WS /viewer`` its WebSocket.

viser (server/viewer/scene.py) listens on 127.0.0.1 only, on its own port; from other machines the view is
reached through the service, behind the same gate as every other read (server/access/gate.py: Host,
Origin on the WebSocket, and, when reads need the token, the token). Two routes, no API operations:

- ``GET /viewer/<path>``: viser's HTTP answer for ``/<path>`` (its client is one self-contained
  ``index.html``), passed on as it came (gzip included) with ``Cache-Control: private, no-cache`` and
  ``frame-ancestors 'self'`` (only the panel may embed it). ``GET /viewer`` redirects to ``/viewer/``.
- ``WS /viewer`` (any path under it): a WebSocket to viser, opened before the browser's is accepted and
  with the sub-protocol viser chose (``viser-v<version>``; a ``bearer.<token>`` offer is not passed on).
  Frames go both ways unchanged (binary and text); at most :data:`MAX_FROM_BROWSER_BYTES` per message
  from the browser and :data:`MAX_FROM_VIEWER_BYTES` from viser, else both sides are closed with 1009.
  A browser that does not read holds back viser's messages (viser then keeps only its latest scene)
  instead of growing the service's send buffer. When one side closes, the other is closed with the same
  code.

viser's client connects its WebSocket to its own address with ``http`` replaced by ``ws``, the query
dropped and one trailing ``/`` removed: loaded from ``/viewer/``, it connects to ``/viewer``, i.e. back
through the service on whatever host and port the browser used.
"""

from __future__ import annotations

import contextlib
import logging

import httpx
import websockets
from fastapi import FastAPI, HTTPException, Request, WebSocket, WebSocketDisconnect
from fastapi.responses import RedirectResponse, Response
from websockets.asyncio.client import connect

from server.access.gate import VIEWER_PATH, WS_TOKEN_PREFIX
from server.websocket_flow import unsent_bytes, until_either, wait_until_read

log = logging.getLogger("tankside.viewer")

MAX_FROM_BROWSER_BYTES = 1024 * 1024  # the browser sends camera moves and GUI input: small messages
MAX_FROM_VIEWER_BYTES = 16 * 1024 * 1024  # the tank's scene is a few kB; a whole scene at once stays far below
MAX_PAGE_BYTES = 8 * 1024 * 1024  # viser's index.html is about 1 MB
UPSTREAM_TIMEOUT_S = 10.0
PASSED_HEADERS = ("content-type", "content-encoding", "last-modified", "etag")
# close codes a WebSocket may send (1005, 1006 and 1015 only report what happened)
_SENDABLE = set(range(1000, 1004)) | set(range(1007, 1015)) | set(range(3000, 5000))


class ViewerUpstream:
    """Where viser listens (always 127.0.0.1), and one HTTP client for its page."""

    def __init__(self, port: int) -> None:
        self.port = port
        self.http = httpx.AsyncClient(base_url=f"http://127.0.0.1:{port}", timeout=UPSTREAM_TIMEOUT_S,
                                      trust_env=False)
        self.ws_url = f"ws://127.0.0.1:{port}/"

    async def aclose(self) -> None:
        await self.http.aclose()


def _upstream(app) -> ViewerUpstream | None:
    return getattr(app.state, "viewer_upstream", None)


def sendable(code: int | None) -> int:
    """A close code that may be sent on: received codes as they are, 'no status' / 'abnormal' as 1000 / 1011."""
    if code is None or code == 1005:
        return 1000
    return code if code in _SENDABLE else 1011


def install(app: FastAPI) -> None:
    """The viewer's routes (before the panel's catch-all mount at /)."""

    @app.get(VIEWER_PATH, include_in_schema=False)
    def viewer_root(request: Request):
        query = request.url.query
        return RedirectResponse(VIEWER_PATH + "/" + (f"?{query}" if query else ""), status_code=307)

    @app.api_route(VIEWER_PATH + "/{path:path}", methods=["GET", "HEAD"], include_in_schema=False)
    async def viewer_page(path: str, request: Request):
        up = _upstream(request.app)
        if up is None:
            raise HTTPException(404, "the 3-D view is off: the service was started with --no-viewer, or viser "
                                "did not start (see the service's log)")
        if "\x00" in path or ".." in path.split("/"):
            raise HTTPException(404, f"{VIEWER_PATH}/{path} names no file of the 3-D view")
        headers = {"accept-encoding": request.headers.get("accept-encoding", "identity")}
        try:
            async with up.http.stream("GET", "/" + path, headers=headers) as r:  # viser answers GET only
                body = bytearray()
                async for chunk in r.aiter_raw():
                    body += chunk
                    if len(body) > MAX_PAGE_BYTES:
                        raise HTTPException(502, f"the 3-D view's answer is larger than {MAX_PAGE_BYTES} bytes")
        except httpx.HTTPError as err:
            raise HTTPException(502, f"the 3-D view does not answer ({type(err).__name__}); see the "
                                "service's log") from None
        out = {k: r.headers[k] for k in PASSED_HEADERS if k in r.headers}
        out["cache-control"] = "private, no-cache"
        out["content-security-policy"] = "frame-ancestors 'self'"
        out["x-content-type-options"] = "nosniff"
        if request.method == "HEAD":
            out["content-length"] = str(len(body))
            return Response(status_code=r.status_code, headers=out)
        return Response(bytes(body), status_code=r.status_code, headers=out)

    async def viewer_socket(ws: WebSocket):
        up = _upstream(ws.app)
        if up is None:
            await ws.close(code=4404, reason="the 3-D view is off")
            return
        offered = [p for p in ws.scope.get("subprotocols", ()) or () if not p.startswith(WS_TOKEN_PREFIX)]
        try:
            viewer = await connect(up.ws_url, subprotocols=offered or None, compression=None, proxy=None,
                                   max_size=MAX_FROM_VIEWER_BYTES, open_timeout=UPSTREAM_TIMEOUT_S,
                                   user_agent_header="tankside viewer proxy")
        except (OSError, TimeoutError, websockets.exceptions.WebSocketException) as err:
            log.warning("the 3-D view's WebSocket did not open: %s", err)
            await ws.close(code=4502, reason="the 3-D view does not answer; see the service's log")
            return
        try:
            await ws.accept(subprotocol=viewer.subprotocol)
            await _relay(ws, viewer)
        finally:
            await viewer.close()

    app.add_api_websocket_route(VIEWER_PATH, viewer_socket)
    app.add_api_websocket_route(VIEWER_PATH + "/{path:path}", viewer_socket)


async def _relay(ws: WebSocket, viewer) -> None:
    """Frames both ways until one side closes; then the other side is closed with its code."""
    unsent = unsent_bytes(ws)  # the browser's unsent bytes, where uvicorn shows them
    closing: dict = {}

    async def browser_to_viewer() -> None:
        while True:
            msg = await ws.receive()
            if msg["type"] == "websocket.disconnect":
                closing["viewer"] = (sendable(msg.get("code")), "")
                return
            data = msg.get("bytes")
            if data is None:
                data = msg.get("text") or ""
            if len(data) > MAX_FROM_BROWSER_BYTES:
                reason = f"a message from the browser is larger than {MAX_FROM_BROWSER_BYTES} bytes"
                closing["viewer"] = closing["browser"] = (1009, reason)
                return
            await viewer.send(data)

    async def viewer_to_browser() -> None:
        try:
            async for data in viewer:
                await wait_until_read(unsent)
                if isinstance(data, bytes):
                    await ws.send_bytes(data)
                else:
                    await ws.send_text(data)
        except websockets.exceptions.ConnectionClosed:
            pass
        code, reason = viewer.close_code, viewer.close_reason or ""
        if code == 1009:
            reason = f"a message from the 3-D view is larger than {MAX_FROM_VIEWER_BYTES} bytes"
        closing["browser"] = (sendable(code), reason)

    await until_either(browser_to_viewer(), viewer_to_browser())
    if "browser" in closing:
        code, reason = closing["browser"]
        with contextlib.suppress(WebSocketDisconnect, RuntimeError, Exception):
            await ws.close(code=code, reason=reason[:120])
    code, reason = closing.get("viewer", (1000, ""))
    with contextlib.suppress(Exception):
        await viewer.close(code=code, reason=reason[:120])
