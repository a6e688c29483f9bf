"""The FastAPI app: ``create_app(settings)`` and its lifespan.

At start the lifespan applies the database migrations, marks trials left running by a crash as
interrupted (their tracks read and analysed), creates the tank service (server/tank/service.py; each trial runs
in a worker process, server/tank/trial_process.py and server/tank/worker.py) and, unless disabled, the 3-D viewer
(viser on 127.0.0.1, served to browsers through /viewer/, server/viewer/proxy.py).
At shutdown a running trial is stopped and stored as interrupted.

The panel (web/) is served at / and its browser libraries at /vendor/<package>/: from the checkout's
web/ and web/node_modules/, or, in an installed wheel, from the copy the build put in server/static/
(server/settings.py, ``Settings.resolved_web_dir``).

Run it with ``tankside serve`` or with any ASGI server:
``uvicorn server.app:create_app --factory`` (settings from TANKSIDE_* variables, server/settings.py).
"""

from __future__ import annotations

import asyncio
import logging
import sys
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, HTTPException
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from controller import __version__
from server import db
from server.access import audit
from server.viewer import proxy as viewer_proxy
from server.access.tokens import TokenCheck
from server.api_document import ERROR_RESPONSES
from server.cache import ResponseCache
from server.malloc_arenas import TrimAfterRequests
from server.errors import install_error_handlers
from server.live import TelemetryHub
from server.retrack_jobs import RetrackJobs
from server.routes import experiments, fish, health, live, meta, replays, results, tanks as tank_routes, trials, video
from server.access.gate import RequestGuard
from server.settings import Settings
from server.tank.registry import TankRegistry
from server.websocket_flow import ExposeWriteBuffer

log = logging.getLogger("tankside.service")

GIL_SWITCH_INTERVAL_S = 0.001


def create_app(settings: Settings | None = None) -> FastAPI:
    """The service. ``settings`` default: from the TANKSIDE_* environment variables."""
    settings = (settings or Settings.from_env()).check()
    cfg = settings.controller_config()
    hub = TelemetryHub()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        # The thread that reads the worker's messages shares the GIL with the event loop (requests,
        # WebSocket clients). A thread that wants the GIL waits up to the switch interval (default
        # 5 ms); 1 ms bounds the delay a busy loop adds to a message on its way to the live stream.
        sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
        settings.data_dir.mkdir(parents=True, exist_ok=True)
        settings.tracks_dir.mkdir(parents=True, exist_ok=True)
        await asyncio.to_thread(db.upgrade, settings.database_url)
        engine = db.make_engine(settings.database_url, settings.db_timeout_s)
        # one tank service per tank record (server/tank/registry.py); "default" is the tank of `serve --tank ...`
        tanks = TankRegistry(settings, engine, hub, asyncio.get_running_loop())
        interrupted = await asyncio.to_thread(tanks.load)
        tank = tanks.default
        app.state.tanks = tanks
        if interrupted:
            log.warning("trials %s were running when the service last stopped: marked interrupted", interrupted)
        app.state.engine = engine
        app.state.tank = tank
        app.state.writer = tank.writer  # events, trial ends and the audit log: retried until stored
        tokens.engine = engine  # named tokens (server/access/tokens.py) are read from the database
        # The 3-D viewer (server/viewer/scene.py) subscribes to the live stream; optional, the panel works without it.
        # viser has no token check of its own: it listens on 127.0.0.1 only, and browsers reach it through
        # the service at /viewer/ (server/viewer/proxy.py), behind the gate like every other read.
        viewer = None
        if settings.viewer:
            try:
                from server.viewer.scene import start_viewer

                viewer = await asyncio.to_thread(start_viewer, "127.0.0.1", settings.viewer_port, cfg)
                hub.subscribers.append(viewer.update)
                app.state.viewer_upstream = viewer_proxy.ViewerUpstream(viewer.server.get_port())
                tank.viewer_url = viewer_proxy.VIEWER_PATH + "/"  # GET /api/live "viewer_url": a path of this service
            except Exception as err:  # noqa: BLE001 - no 3-D view is no reason to stop the service
                log.warning("the 3-D viewer did not start (%s); the panel works without it", err)
        try:
            yield
        finally:
            await asyncio.to_thread(tanks.shutdown)
            if viewer is not None:
                upstream = getattr(app.state, "viewer_upstream", None)
                if upstream is not None:
                    await upstream.aclose()
                await asyncio.to_thread(viewer.close)
            engine.dispose()

    app = FastAPI(
        title="Tankside",
        version=__version__,
        description="Closed-loop leadership experiments with a robot fish: fish, experiments, the trial "
        "queue, the tank controller and its live stream. See docs/api.md.",
        lifespan=lifespan,
        responses=ERROR_RESPONSES,  # every operation documents the errors it can answer (server/api_document.py)
    )
    app.state.settings = settings
    app.state.hub = hub
    app.state.retracks = RetrackJobs()  # re-tracks of finished trials' videos (server/retrack_jobs.py)
    tokens = TokenCheck(settings.service_token())
    app.state.tokens = tokens
    install_error_handlers(app)  # NotFound 404, Conflict 409, validation 422, integrity 409 (server/errors.py)
    app.add_middleware(ExposeWriteBuffer)
    app.add_middleware(TrimAfterRequests)  # freed malloc pages back to the system (server/malloc_arenas.py)
    app.add_middleware(ResponseCache, enabled=not settings.database_shared, state=app.state)
    for r in (health, meta, fish, experiments, trials, video, live, audit, replays):
        app.include_router(r.router)
    tank_routes.install(app)  # /api/tanks: records, emergency stop, camera, calibration (server/tank/registry.py)
    results.install(app, cfg)  # results, figures, CSV, archive; its cache follows the live stream
    viewer_proxy.install(app)  # the 3-D view at /viewer/ (its page and WebSocket, from viser on 127.0.0.1)
    _mount_web(app, settings.resolved_web_dir)
    app.add_middleware(audit.AuditTrail)  # who changed what (server/access/audit.py)
    # outermost: Host, Origin, token before the body, JSON-only bounded bodies (server/access/gate.py)
    app.add_middleware(RequestGuard, tokens=tokens, reads_need_token=settings.token_for_reads,
                       allowed_hosts=settings.split_list(settings.allowed_hosts),
                       allowed_origins=settings.split_list(settings.allowed_origins),
                       max_body_bytes=settings.max_body_bytes)
    return app


def _mount_web(app: FastAPI, web: Path) -> None:
    """The browser panel: web/ at /, and web/node_modules/<pkg>/ at /vendor/<pkg>/ (dist/ first)."""
    modules = web / "node_modules"

    @app.get("/vendor/{package}/{path:path}", include_in_schema=False)
    def vendor(package: str, path: str):
        if "\x00" in package or "\x00" in path:
            raise HTTPException(404, "a path with a NUL character names no file")
        root = modules / package
        for base in (root / "dist", root):
            f = (base / path).resolve()
            if f.is_file() and f.is_relative_to(modules.resolve()):
                return FileResponse(f)
        raise HTTPException(404, f"/vendor/{package}/{path} not found (is the panel built? see docs/service.md)")

    if (web / "index.html").is_file():
        app.mount("/", StaticFiles(directory=web, html=True), name="web")
    else:
        @app.get("/", include_in_schema=False)
        def root():
            return {"service": "tankside", "version": __version__, "api": "/docs",
                    "panel": "not built (web/index.html missing)"}
