"""GET /api/live (the current state) and WS /ws/live (hello, then telemetry, events, prompts, trials, health),
of one tank: ``?tank=NAME`` (default: the default tank); and on every tank's stream the prompts waiting on
every tank (the hello's ``prompts``, then a ``prompts`` message at each change)."""

from __future__ import annotations

from fastapi import APIRouter, Response, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool

from controller.messages import Hello
from server.deps import TankDep
from server.live import encode
from server.websocket_flow import unsent_bytes, until_either, wait_until_read

router = APIRouter(tags=["live"])

@router.get("/api/live")
async def live_state(tank: TankDep):
    """The current state (the hello message's ``live`` object). Encoded here in one go: the trace
    grows to thousands of numbers, which FastAPI's generic encoder would walk one by one."""
    return Response(encode(tank.live_state()), media_type="application/json")


@router.websocket("/ws/live")
async def live_stream(ws: WebSocket):
    """Each client gets its own bounded queue (drop-oldest): a stalled client only loses its own
    messages. The connection is read only to notice the client leaving."""
    # a browser sends its token as the sub-protocol "bearer.<token>" next to "tankside" (server/access/gate.py)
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
        await ws.send_text(encode(Hello(state, prompts).to_json()))

        unsent = unsent_bytes(ws)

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
