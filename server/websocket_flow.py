"""Flow control shared by the service's WebSockets (the live stream, server/routes/live.py, and the 3-D
view's relay, server/viewer/proxy.py): see how much a client has not read yet, hold messages back while it
is behind, and run a socket's two directions until one ends."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import WebSocket, WebSocketDisconnect

# A client whose connection holds more than this many unsent bytes gets nothing more until it has read
# them: its queue fills and drops its oldest messages. (The ASGI server's own flow control is not relied
# upon: uvicorn's websockets-sansio buffers without limit.)
WRITE_BUFFER_LIMIT_BYTES = 64 * 1024
WRITE_WAIT_S = 0.02
WRITE_BUFFER_KEY = "tankside.write_buffer_size"


class ExposeWriteBuffer:
    """ASGI middleware: for WebSocket connections served by uvicorn, puts the transport's
    ``get_write_buffer_size`` into the scope, so that a stream can see its client falling behind."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] == "websocket":
            transport = getattr(getattr(send, "__self__", None), "transport", None)
            fn = getattr(transport, "get_write_buffer_size", None)
            if callable(fn):
                scope[WRITE_BUFFER_KEY] = fn
        await self.app(scope, receive, send)


def unsent_bytes(ws: WebSocket):
    """The connection's unsent bytes (a callable), where the ASGI server lets us see them."""
    return ws.scope.get(WRITE_BUFFER_KEY)


async def wait_until_read(unsent) -> None:
    """Hold the next message back while the client has more than WRITE_BUFFER_LIMIT_BYTES unread
    (``unsent``: the connection's unsent bytes, None where the ASGI server does not show them)."""
    if unsent is not None:
        while unsent() > WRITE_BUFFER_LIMIT_BYTES:
            await asyncio.sleep(WRITE_WAIT_S)


async def until_either(*coroutines) -> None:
    """Run the coroutines (one WebSocket's directions) until the first returns; cancel the others and wait
    for them, whatever they raise on the way out (the socket they used may be closed by then)."""
    tasks = [asyncio.create_task(c) for c in coroutines]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        for t in tasks:
            with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError, Exception):
                await t
