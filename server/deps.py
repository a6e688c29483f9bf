"""Request dependencies: the database session, the tank service, the telemetry hub, the access check."""

from __future__ import annotations

from collections.abc import AsyncIterator
from typing import Annotated

from fastapi import Depends, Request
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.exc import IntegrityError
from sqlmodel import Session

from server.errors import Conflict
from server.live import TelemetryHub
from server.settings import Settings
from server.tank.service import TankService

READ_METHODS = ("GET", "HEAD", "OPTIONS")


# The dependencies are async on purpose: FastAPI runs sync ones in its thread pool, and each hop to a
# thread costs far more than these few lines (on a loaded machine, milliseconds).
async def get_session(request: Request) -> AsyncIterator[Session]:
    """One session per request; a request that fails is rolled back, so it changes nothing."""
    with Session(request.app.state.engine) as session:
        try:
            yield session
        except Exception:
            session.rollback()
            raise


async def get_tank(request: Request) -> TankService:
    """The tank a request is about (server/tank/registry.py): ``?tank=NAME``; else, for /api/trials/{trial_id}/...,
    the tank running (or that ran) that trial; else the default tank."""
    tanks = getattr(request.app.state, "tanks", None)
    if tanks is None:
        return request.app.state.tank
    name = request.query_params.get("tank")
    if name:
        return tanks.get(name)
    trial_id = request.path_params.get("trial_id")
    if trial_id is not None:
        try:
            return tanks.for_trial(int(trial_id))
        except ValueError:
            pass
    return tanks.default


async def get_hub(request: Request) -> TelemetryHub:
    return request.app.state.hub


async def get_settings(request: Request) -> Settings:
    return request.app.state.settings


SessionDep = Annotated[Session, Depends(get_session)]
TankDep = Annotated[TankService, Depends(get_tank)]
HubDep = Annotated[TelemetryHub, Depends(get_hub)]
SettingsDep = Annotated[Settings, Depends(get_settings)]


_bearer = HTTPBearer(auto_error=False, description="a token: the service's (--token, TANKSIDE_TOKEN, "
                     "--token-file) or a person's (tankside token create NAME)")


async def require_token(_credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)]) -> None:
    """Declares the bearer scheme in the API document. The token itself is checked by the gate
    (server/access/gate.py) before the request's body is read: changing requests need it once a token is
    configured, reads too beyond loopback."""


AuthDep = Depends(require_token)


def commit_or_409(session: Session, conflict: str) -> None:
    """Commit; if the database refuses it (a unique or partial index), roll back and raise Conflict
    (409) with ``conflict``, so that a failed request changes nothing."""
    try:
        session.commit()
    except IntegrityError:
        session.rollback()
        raise Conflict(conflict) from None
