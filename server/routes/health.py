"""GET /api/health: the service is up, its database answers, and the running trial's track is being written."""

from __future__ import annotations

import threading
from pathlib import Path

from fastapi import APIRouter, HTTPException, Request
from sqlalchemy import text

from controller import __version__
from server import malloc_arenas
from server.deps import SessionDep, SettingsDep, TankDep

router = APIRouter(tags=["health"])


@router.get("/api/health")
async def health(request: Request, session: SessionDep, settings: SettingsDep, tank: TankDep):
    try:
        revision = session.exec(text("SELECT version_num FROM alembic_version")).scalar()
    except Exception as err:  # noqa: BLE001
        raise HTTPException(503, f"the database does not answer: {err}") from None
    active = tank.active
    return {
        "status": "ok",
        "version": __version__,
        "database_revision": revision,
        "tank": settings.tank,
        "sim_speed": settings.sim_speed,
        "running_trial_id": active.trial_id if active is not None else None,
        # the running trial's track file on a full disk (what waits in memory), None while it takes every flush
        "track_disk": (tank.health or {}).get("track") if active is not None else None,
        # the running trial's video: recording, or stopped (a full disk ...) and why; None without one
        "video": ((tank.health or {}).get("tracking") or {}).get("video") if active is not None else None,
        "auth": request.app.state.tokens.enabled,  # changes need a token (server/access/gate.py)
        "reads_need_token": settings.token_for_reads,
    }


@router.get("/api/health/steps")
async def control_step_times(tank: TankDep):
    """Compute time of the control steps of the running (or last) trial: is the loop keeping up?"""
    durations = sorted(tank.last_steps)
    late = sorted(getattr(tank, "last_late", []))
    n = len(durations)
    if n == 0:
        return {"trial_id": tank.last_trial_id, "n": 0}

    def pct(q: float) -> float:
        return round(1000.0 * durations[min(n - 1, int(q * n))], 4)

    return {
        "trial_id": tank.last_trial_id,
        "n": n,
        "mean_ms": round(1000.0 * sum(durations) / n, 4),
        "p50_ms": pct(0.50),
        "p99_ms": pct(0.99),
        "max_ms": round(1000.0 * durations[-1], 4),
        "period_ms": round(1000.0 * tank.cfg.dt_s / tank.speed, 4),
        # how much later than its schedule a step started (?tank=NAME: that tank's last trial)
        "late_p99_ms": round(1000.0 * late[min(len(late) - 1, int(0.99 * len(late)))], 4) if late else None,
        "late_max_ms": round(1000.0 * late[-1], 4) if late else None,
    }


def rss_mb() -> float | None:
    """This process's resident memory (Linux: /proc/self/status), None where it cannot be read."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return round(int(line.split()[1]) / 1024, 1)
    except OSError:
        pass
    return None


@router.get("/api/health/memory")
async def memory(request: Request):
    """The service's memory and what its caches hold (each bounded, docs/service.md "Memory")."""
    state = request.app.state
    cache = getattr(state, "response_cache", None)
    results = getattr(state, "results", None)
    tanks = getattr(state, "tanks", None)
    return {"rss_mb": rss_mb(), "threads": threading.active_count(),
            "tanks": len(tanks.services) if tanks is not None else None, "malloc": malloc_arenas.sizes(),
            "response_cache": cache.sizes() if cache is not None else None,
            "results_cache": results.sizes() if results is not None else None}
