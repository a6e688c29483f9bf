"""The service's gate (pure ASGI middleware, outermost): checks every request before the app reads it.

In this order, each refusal a JSON ``{"detail": ...}`` that says what to fix:

1. **Host** (all requests, 421): an IP address, ``localhost`` or a name listed in ``allowed_hosts``. A web
   page that rebinds its own DNS name to 127.0.0.1 sends its own name and is refused.
2. **Origin** (changing requests and the WebSocket, 403): absent (scripts, curl), the service's own origin
   (the panel) or one listed in ``allowed_origins``. Another web page cannot drive the tank.
3. **Method** (405 with ``Allow``): a method no route of that /api/ path serves.
4. **Token** (401): with a token configured (the service's, or any person's, server/access/tokens.py), changing
   requests need ``Authorization: Bearer <token>``; with ``reads_need_token`` (on by default beyond
   loopback) so do reads of /api/ (not /api/health), track files, the live stream and the 3-D view
   (/viewer/, server/viewer/proxy.py). Checked before the body is read. The WebSocket may carry the
   token as a sub-protocol ``bearer.<token>`` (browsers cannot set headers on a WebSocket). Reads of
   the 3-D view (its page and its WebSocket, GET only) may carry it as the cookie ``tankside_token``
   (path /viewer, SameSite=Strict, set by the panel): the page is loaded by an iframe and viser's own
   client opens the WebSocket, neither of which can send a header or a sub-protocol of ours. The
   cookie counts for nothing else, so another site cannot use it to change data. A revoked person's
   token is refused (401, naming whose token was revoked) wherever it is offered, also on loopback and
   for reads that need no token (not /api/health): a script still using it learns at once, rather than passing as anonymous.
5. **Body** (415, 413): a changing request to /api/ with a body must send ``Content-Type:
   application/json`` (an HTML form or ``text/plain`` cannot); at most ``max_body_bytes``, refused from
   ``Content-Length`` before reading, or as soon as a chunked body goes over.

The person's name (a token's name, :data:`server.access.tokens.ANONYMOUS` without any token) is put in the
request's state as ``actor`` for the audit log (server/access/audit.py). An exception no handler answered
becomes a JSON 500 here, so the connection stays usable (Starlette's own handler closes it).
"""

from __future__ import annotations

import asyncio
import ipaddress
import json
import logging
import re
from urllib.parse import unquote, urlsplit

from starlette.requests import cookie_parser

from server.access.tokens import ANONYMOUS, SERVICE_TOKEN_NAME, TokenCheck, token_sha256

log = logging.getLogger("tankside.security")

READ_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
MAX_BODY_BYTES = 64 * 1024
ALWAYS_OPEN = ("/api/health",)  # answers monitors and start-up checks without a token
WS_TOKEN_PREFIX = "bearer."
WS_SUBPROTOCOL = "tankside"
VIEWER_PATH = "/viewer"  # the 3-D view through the service (server/viewer/proxy.py)
VIEWER_TOKEN_COOKIE = "tankside_token"


def _header(scope, name: bytes) -> str | None:
    for k, v in scope.get("headers", ()):
        if k == name:
            return v.decode("latin-1")
    return None


def split_host(host: str) -> tuple[str, str | None]:
    """'name:port' / '[::1]:port' / 'name' -> (name in lower case, port or None)."""
    host = host.strip().lower()
    if host.startswith("["):
        end = host.find("]")
        if end < 0:
            return host, None
        name, rest = host[1:end], host[end + 1:]
        return name, rest[1:] if rest.startswith(":") else None
    if host.count(":") == 1:
        name, port = host.split(":")
        return name, port
    return host, None


def is_ip(name: str) -> bool:
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True


def host_allowed(host: str | None, allowed: tuple[str, ...]) -> bool:
    """An IP address (no DNS name to rebind), localhost, or an allowed name."""
    if host is None:
        return True
    name, _ = split_host(host)
    return is_ip(name) or name == "localhost" or name in allowed


def origin_allowed(origin: str | None, host: str | None, scheme: str, allowed: tuple[str, ...]) -> bool:
    """No Origin (not a browser), the service's own origin, or an allowed one."""
    if origin is None:
        return True
    origin = origin.strip().lower()
    if origin in allowed:
        return True
    if origin == "null" or host is None:
        return False
    parts = urlsplit(origin)
    if parts.scheme not in ("http", "https") or not parts.hostname:
        return False
    default = {"http": "80", "https": "443", "ws": "80", "wss": "443"}
    own_scheme = {"ws": "http", "wss": "https"}.get(scheme, scheme)  # a WebSocket's page is http(s)
    if parts.scheme != own_scheme:  # http://host:port is another origin than https://host:port
        return False
    o_port = str(parts.port) if parts.port else default[parts.scheme]
    h_name, h_port = split_host(host)
    if h_port is None:
        h_port = default.get(scheme, "80")
    return parts.hostname == h_name and o_port == h_port


def is_json_type(content_type: str) -> bool:
    main = content_type.split(";", 1)[0].strip().lower()
    return main == "application/json" or (main.startswith("application/") and main.endswith("+json"))


def is_viewer_path(path: str) -> bool:
    return path == VIEWER_PATH or path.startswith(VIEWER_PATH + "/")


def needs_token_for_read(path: str) -> bool:
    if path in ALWAYS_OPEN:
        return False
    return path.startswith("/api/") or path.startswith("/ws/") or is_viewer_path(path)


def viewer_cookie_token(scope) -> str | None:
    """The token the panel put in the cookie ``tankside_token`` for the 3-D view (URL-encoded). Parsed
    as browsers send cookies (Starlette's parser): another application's odd cookie on the same host
    does not hide it."""
    raw = _header(scope, b"cookie")
    value = cookie_parser(raw).get(VIEWER_TOKEN_COOKIE) if raw else None
    return unquote(value) if value else None


REVOKED_CHECK_S = 0.5  # an open stream's person's token is checked this often (closed within 2 s of a revoke)
REVOKED_CLOSE_CODE = 4401


async def watch_revocation(app, scope, receive, send, tokens: TokenCheck, sha256: str, actor: str) -> None:
    """Run a WebSocket (the live stream, the 3-D view's relay) opened with a person's token, and close it
    (code 4401, the reason naming the person) once that token is revoked: checked every REVOKED_CHECK_S."""
    revoked = asyncio.Event()

    async def receive_or_revoked():
        if revoked.is_set():
            return {"type": "websocket.disconnect", "code": REVOKED_CLOSE_CODE}
        got = asyncio.ensure_future(receive())
        gone = asyncio.ensure_future(revoked.wait())
        await asyncio.wait({got, gone}, return_when=asyncio.FIRST_COMPLETED)
        if got.done():
            gone.cancel()
            return got.result()
        got.cancel()
        return {"type": "websocket.disconnect", "code": REVOKED_CLOSE_CODE}

    async def send_unless_revoked(message) -> None:
        if revoked.is_set():
            raise RuntimeError("the stream was closed: its token was revoked")
        await send(message)

    stream = asyncio.ensure_future(app(scope, receive_or_revoked, send_unless_revoked))
    while not stream.done():
        await asyncio.wait({stream}, timeout=REVOKED_CHECK_S)
        if stream.done() or await asyncio.to_thread(tokens.still_active, sha256):
            continue
        revoked.set()
        log.warning("the token of %s was revoked: its open stream %s is closed", actor, scope.get("path"))
        await asyncio.to_thread(tokens.refresh, True)  # and its requests are refused from now on, not in 2 s
        try:
            await send({"type": "websocket.close", "code": REVOKED_CLOSE_CODE,
                        "reason": f"the token of {actor} was revoked"[:120]})
        except Exception:  # noqa: BLE001 - the connection is gone already
            pass
        stream.cancel()
    try:
        await stream
    except asyncio.CancelledError:
        if not revoked.is_set():
            raise


def ws_token(scope) -> str | None:
    """The token a browser's WebSocket offers as the sub-protocol 'bearer.<token>'."""
    for proto in scope.get("subprotocols", ()) or ():
        if proto.startswith(WS_TOKEN_PREFIX):
            return proto[len(WS_TOKEN_PREFIX):]
    return None


def route_methods(app) -> list[tuple[re.Pattern, set[str]]]:
    """(path pattern, methods) of every API operation of the app (HEAD with GET). Read off the routes:
    building the whole API document for this took a fifth of the service's start."""
    from fastapi import routing

    if hasattr(routing, "iter_route_contexts"):  # FastAPI >= 0.16x keeps included routers as such
        found = [(c.path_format, c.methods) for c in routing.iter_route_contexts(app.routes)
                 if isinstance(c.original_route, routing.APIRoute) and getattr(c, "include_in_schema", True)]
    else:
        found = [(r.path_format, r.methods) for r in app.routes
                 if isinstance(r, routing.APIRoute) and r.include_in_schema]
    out = []
    for template, route_methods_ in found:
        methods = {m.upper() for m in route_methods_ or ()} & {"GET", "POST", "PUT", "PATCH", "DELETE"}
        if "GET" in methods:
            methods.add("HEAD")
        rx = re.compile("^" + re.sub(r"\\\{[^/]+?\\\}", "[^/]+", re.escape(template)) + "$")
        out.append((rx, methods))
    return out


def allowed_methods(routes: list[tuple[re.Pattern, set[str]]], path: str) -> set[str]:
    """The methods served at ``path``; empty if no operation matches. (Without this the panel's
    catch-all mount would answer another method on an /api/ path with its own 405.)"""
    out: set[str] = set()
    for rx, methods in routes:
        if rx.match(path):
            out |= methods
    return out


class RequestGuard:
    def __init__(self, app, *, tokens: TokenCheck, reads_need_token: bool = False,
                 allowed_hosts: tuple[str, ...] = (), allowed_origins: tuple[str, ...] = (),
                 max_body_bytes: int = MAX_BODY_BYTES) -> None:
        self.app = app
        self.tokens = tokens
        self.reads_need_token = reads_need_token
        self.allowed_hosts = tuple(h.lower() for h in allowed_hosts)
        self.allowed_origins = tuple(o.lower().rstrip("/") for o in allowed_origins)
        self.max_body_bytes = max_body_bytes
        self._routes = None  # from the API document, at the first request

    async def __call__(self, scope, receive, send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        path = scope.get("path", "")
        method = scope.get("method", "GET") if kind == "http" else "GET"
        changing = kind == "http" and method not in READ_METHODS
        host = _header(scope, b"host")
        if not host_allowed(host, self.allowed_hosts):
            await self._refuse(scope, send, 421, f"this service does not answer to the host name "
                               f"{split_host(host)[0]!r}; use its IP address or localhost, or add the name "
                               "to allowed_hosts (--allowed-host, TANKSIDE_ALLOWED_HOSTS)")
            return
        if kind == "http" and path.startswith("/api/"):
            if self._routes is None:
                self._routes = route_methods(scope["app"])
            allowed = allowed_methods(self._routes, path)
            if allowed and method not in allowed:
                await self._refuse(scope, send, 405, f"{method} is not a method of {path}; use "
                                   f"{', '.join(sorted(allowed))}", allow=", ".join(sorted(allowed)))
                return
        if changing or kind == "websocket":
            origin = _header(scope, b"origin")
            scheme = scope.get("scheme", "http")
            if not origin_allowed(origin, host, scheme, self.allowed_origins):
                await self._refuse(scope, send, 403, f"requests from the web page at {origin} may not change "
                                   "data or open the live stream; use the panel served by this service, or "
                                   "add the origin to allowed_origins (--allowed-origin)")
                return
        # -- the token, before anything reads the body --
        if self.tokens.stale():
            await asyncio.to_thread(self.tokens.refresh)
        authorization = _header(scope, b"authorization")
        if authorization is None and kind == "websocket":
            t = ws_token(scope)
            authorization = f"Bearer {t}" if t else None
        if authorization is None and not changing and is_viewer_path(path):
            t = viewer_cookie_token(scope)
            authorization = f"Bearer {t}" if t else None
        actor = self.tokens.identify(authorization) if authorization else None
        if (kind == "websocket" and authorization and actor is None and self.tokens.revoked(authorization) is None
                and self.tokens.given(authorization)):
            # a stream offering a token the cache does not know yet (made in the last TOKEN_CACHE_S): read the
            # tokens now, or a stream opened on loopback, where reads need none, would count as anonymous and
            # outlive the revoke of the token it was opened with
            await asyncio.to_thread(self.tokens.refresh, True)
            actor = self.tokens.identify(authorization)
        revoked_owner = (self.tokens.revoked(authorization)
                         if authorization and actor is None and not path.startswith(ALWAYS_OPEN) else None)
        if revoked_owner is not None:  # also where no token is needed (reads, or loopback without tokens)
            await self._refuse(scope, send, 401, f"the token of {revoked_owner} was revoked; send no token "
                               "(where none is needed) or a valid one (tankside token create NAME)", auth=True)
            return
        if self.tokens.enabled:
            needed = changing or (self.reads_need_token and needs_token_for_read(path))
            if needed and actor is None:
                what = "changes data" if changing else "reads data"
                where = (" (in a browser: save the token under 'Access token' in the panel, then open the "
                         "3D view from the live page)") if is_viewer_path(path) and not changing else ""
                await self._refuse(scope, send, 401, f"this request {what} and needs the header "
                                   "'Authorization: Bearer <token>' with the service's token or a person's "
                                   f"token (tankside token create NAME){where}", auth=True)
                return
        scope.setdefault("state", {})["actor"] = actor or ANONYMOUS
        if kind == "websocket":
            given = self.tokens.given(authorization)
            if actor not in (None, SERVICE_TOKEN_NAME) and given:  # a person's token: closed once revoked
                await watch_revocation(self.app, scope, receive, send, self.tokens, token_sha256(given), actor)
            else:
                await self.app(scope, receive, send)
            return
        # -- the body: JSON only, bounded --
        if changing and path.startswith("/api/"):
            ctype = _header(scope, b"content-type")
            length = _header(scope, b"content-length")
            chunked = "chunked" in (_header(scope, b"transfer-encoding") or "").lower()
            has_body = chunked or (length is not None and length.strip() not in ("", "0"))
            if (has_body or ctype is not None) and not is_json_type(ctype or ""):
                await self._refuse(scope, send, 415, "send the request body as JSON with the header "
                                   f"'Content-Type: application/json' (got {ctype or 'no content type'})")
                return
            if length is not None:
                try:
                    n = int(length)
                except ValueError:
                    await self._refuse(scope, send, 400, "Content-Length is not a number")
                    return
                if n > self.max_body_bytes:
                    await self._refuse(scope, send, 413, f"the request body has {n} bytes; at most "
                                       f"{self.max_body_bytes} are accepted")
                    return
        await self._call(scope, receive, send, changing)

    async def _call(self, scope, receive, send, changing: bool) -> None:
        started = False
        too_large = False
        limit = self.max_body_bytes
        received = 0

        async def bounded_receive():
            # a body that grows past the limit (chunked): answer 413 at once; the app sees the client leave
            nonlocal received, too_large, started
            if too_large:
                return {"type": "http.disconnect"}
            msg = await receive()
            if msg["type"] == "http.request" and changing:
                received += len(msg.get("body", b""))
                if received > limit:
                    too_large = True
                    if not started:
                        started = True
                        await self._refuse(scope, send, 413, f"the request body has more than {limit} bytes; "
                                           f"at most {limit} are accepted")
                    return {"type": "http.disconnect"}
            return msg

        async def tracking_send(message):
            nonlocal started
            if too_large:
                return  # the 413 has been sent
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, bounded_receive, tracking_send)
        except Exception as err:  # noqa: BLE001 - answer in JSON and keep the connection
            if too_large:
                return
            log.exception("%s %s failed", scope.get("method"), scope.get("path"))
            if not started:
                await self._refuse(scope, send, 500, f"internal error ({type(err).__name__}); nothing was "
                                   "changed; see the service's log")

    async def _refuse(self, scope, send, status: int, detail: str, auth: bool = False, allow: str | None = None) -> None:
        if scope["type"] == "websocket":
            # before accepting: the client sees an HTTP 403 and the close code
            await send({"type": "websocket.close", "code": 4000 + status, "reason": detail[:120]})
            return
        body = json.dumps({"detail": detail}).encode()
        headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
        if auth:
            headers.append((b"www-authenticate", b"Bearer"))
        if allow is not None:
            headers.append((b"allow", allow.encode()))
        await send({"type": "http.response.start", "status": status, "headers": headers})
        await send({"type": "http.response.body", "body": body})
