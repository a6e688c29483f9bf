"""GET /api/live (the current state) and WS /ws/live (hello, then telemetry, events, prompts, trials)."""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool

from server.deps import TankDep
from server.live import encode

router = APIRouter(tags=["live"])


@router.get("/api/live")
async def live_state(tank: TankDep):
    return tank.live_state()


@router.websocket("/ws/live")
async def live_stream(ws: WebSocket):
    """Each client gets its own bounded queue (drop-oldest): a stalled client only loses its own
    messages. The connection is read only to notice the client leaving."""
    await ws.accept()
    app = ws.app
    hub, tank = app.state.hub, app.state.tank
    client = hub.connect()  # before the snapshot, so that nothing between the two is missed
    try:
        state = await run_in_threadpool(tank.live_state)
        await ws.send_text(encode({"type": "hello", "live": state}))

        async def send() -> None:
            q = client.queue
            while True:
                await ws.send_text(await q.get())

        async def receive() -> None:
            while True:
                msg = await ws.receive()
                if msg["type"] == "websocket.disconnect":
                    return

        tasks = [asyncio.create_task(send()), asyncio.create_task(receive())]
        try:
            await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
        finally:
            for t in tasks:
                t.cancel()
            for t in tasks:
                with contextlib.suppress(asyncio.CancelledError, WebSocketDisconnect, RuntimeError, Exception):
                    await t
    except (WebSocketDisconnect, RuntimeError):
        pass
    finally:
        hub.disconnect(client)
