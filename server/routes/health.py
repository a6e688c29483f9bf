"""GET /api/health: the service is up and its database answers."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from sqlalchemy import text

from controller import __version__
from server.deps import SessionDep, SettingsDep, TankDep

router = APIRouter(tags=["health"])


@router.get("/api/health")
def health(session: SessionDep, settings: SettingsDep, tank: TankDep):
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
        "auth": settings.token is not None,
    }
