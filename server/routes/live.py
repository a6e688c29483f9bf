"""GET /api/live (the current state) and WS /ws/live (hello, then telemetry, events, prompts, trials, health),
of one tank: ``?tank=NAME`` (default: the default tank); and on every tank's stream the prompts waiting on
every tank (the hello's ``prompts``, then a ``prompts`` message at each change)."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, Response, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool

from server.deps import TankDep
from server.live import encode

router = APIRouter(tags=["live"])

# A client whose connection holds more than this many unsent bytes gets nothing more until it has read
# them: its queue fills and drops its oldest messages. (The ASGI server's own flow control is not relied
# upon: uvicorn's websockets-sansio buffers without limit.)
WRITE_BUFFER_LIMIT_BYTES = 64 * 1024
WRITE_WAIT_S = 0.02


WRITE_BUFFER_KEY = "tankside.write_buffer_size"


class ExposeWriteBuffer:
    """ASGI middleware: for WebSocket connections served by uvicorn, puts the transport's
    ``get_write_buffer_size`` into the scope, so that the live stream can see a client falling behind."""

    def __init__(self, app) -> None:
        self.app = app

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] == "websocket":
            transport = getattr(getattr(send, "__self__", None), "transport", None)
            fn = getattr(transport, "get_write_buffer_size", None)
            if callable(fn):
                scope[WRITE_BUFFER_KEY] = fn
        await self.app(scope, receive, send)


def _unsent_bytes(ws: WebSocket):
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


@router.get("/api/live")
async def live_state(tank: TankDep):
    """The current state (the hello message's ``live`` object). Encoded here in one go: the trace
    grows to thousands of numbers, which FastAPI's generic encoder would walk one by one."""
    return Response(encode(tank.live_state()), media_type="application/json")


@router.websocket("/ws/live")
async def live_stream(ws: WebSocket):
    """Each client gets its own bounded queue (drop-oldest): a stalled client only loses its own
    messages. The connection is read only to notice the client leaving."""
    # a browser sends its token as the sub-protocol "bearer.<token>" next to "tankside" (server/security.py)
    app = ws.app
    tanks = getattr(app.state, "tanks", None)
    name = ws.query_params.get("tank")
    if tanks is not None and name and name not in tanks.services:
        await ws.close(code=4404, reason=f"tank {name!r} not found")
        return
    await ws.accept(subprotocol="tankside" if "tankside" in ws.scope.get("subprotocols", ()) else None)
    tank = app.state.tank if tanks is None else tanks.get(name or None)  # ?tank=NAME, default: the default tank
    hub = tank.hub
    client = hub.connect()  # before the snapshot, so that nothing between the two is missed
    try:
        state = await run_in_threadpool(tank.live_state)
        # the prompts waiting on every tank (then each change as a ``prompts`` message, server/live.py)
        prompts = [tank.prompts_message()] if tanks is None else tanks.prompts_everywhere()
        await ws.send_text(encode({"type": "hello", "live": state, "prompts": prompts}))

        unsent = _unsent_bytes(ws)

        async def send() -> None:
            q = client.queue
            while True:
                text = await q.get()
                await wait_until_read(unsent)
                await ws.send_text(text)

        async def receive() -> None:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    return

        await until_either(send(), receive())
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        hub.disconnect(client)
